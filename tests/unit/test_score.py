"""Estimates are matched to true targets one to one, nearest first."""

from __future__ import annotations

import pytest

from gcs.score import score_targets


def test_each_target_gets_its_nearest_estimate_once() -> None:
    scores = score_targets(
        truth_ne=[(0.0, 0.0), (1000.0, 0.0)],
        estimates=[(990.0, 0.0, 50.0), (3.0, 4.0, 20.0)],
        match_radius_m=500.0,
    )
    assert [s.error_m for s in scores] == [pytest.approx(5.0), pytest.approx(10.0)]
    assert [s.pinpointed_s for s in scores] == [20.0, 50.0]


def test_far_or_missing_estimates_leave_the_target_unmatched() -> None:
    (far,) = score_targets([(0.0, 0.0)], [(900.0, 0.0, None)], match_radius_m=500.0)
    assert far.error_m is None and far.estimate_north_m is None
    (none,) = score_targets([(0.0, 0.0)], [], match_radius_m=500.0)
    assert none.error_m is None
