"""Scoring a run: the GCS's target estimates against the simulator's truth.

Only the launcher behind ``gcs run`` and the campaign call this, with the
truth the simulator wrote to ``truth.json``; the search itself never sees it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

#: Two vehicles closer than this (metres, 3-D, centre to centre) have collided:
#: a Puma's main rotor is about 15 m across.
COLLISION_SEPARATION_M = 15.0
#: The separation the fleet is meant to keep, metres.
SAFE_SEPARATION_M = 100.0


@dataclass(frozen=True)
class TargetScore:
    """One true target and the estimate matched to it (None when none was)."""

    true_north_m: float
    true_east_m: float
    estimate_north_m: float | None
    estimate_east_m: float | None
    error_m: float | None
    pinpointed_s: float | None


def score_targets(
    truth_ne: Sequence[tuple[float, float]],
    estimates: Sequence[tuple[float, float, float | None]],
    match_radius_m: float,
) -> list[TargetScore]:
    """Match estimates to true targets, nearest pairs first, one estimate per target.

    Parameters
    ----------
    truth_ne : sequence of (north_m, east_m)
        True target centres.
    estimates : sequence of (north_m, east_m, pinpointed_s or None)
        The GCS's estimates.
    match_radius_m : float
        Pairs farther apart than this are not matched (the estimate is of
        something else); use the detection range, scan plus target radius.
    """
    pairs = sorted(
        (math.hypot(tn - en, te - ee), i, j)
        for i, (tn, te) in enumerate(truth_ne)
        for j, (en, ee, _) in enumerate(estimates)
    )
    matched: dict[int, int] = {}
    used: set[int] = set()
    for distance, i, j in pairs:
        if distance <= match_radius_m and i not in matched and j not in used:
            matched[i] = j
            used.add(j)
    scores = []
    for i, (tn, te) in enumerate(truth_ne):
        if i in matched:
            en, ee, when = estimates[matched[i]]
            scores.append(TargetScore(tn, te, en, ee, math.hypot(tn - en, te - ee), when))
        else:
            scores.append(TargetScore(tn, te, None, None, None, None))
    return scores
