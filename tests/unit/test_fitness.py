"""Primary sensor: fitness = overlap area / target area (paper Eqn 3), best over targets."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from geometry.circles import fitness, overlap_area_m2
from simfleet.sensors import scan_fitness
from simfleet.world import Targets

R = 250.0


def lens_fraction(d: float, r: float) -> float:
    """Two equal circles of radius r, centres d apart: overlap / circle area, by hand."""
    return (2 * r * r * math.acos(d / (2 * r)) - 0.5 * d * math.sqrt(4 * r * r - d * d)) / (
        math.pi * r * r
    )


def test_one_at_zero_offset_zero_at_and_beyond_500_m() -> None:
    assert fitness(0.0, R, R) == pytest.approx(1.0)
    assert fitness(500.0, R, R) == 0.0
    assert fitness(800.0, R, R) == 0.0


@pytest.mark.parametrize(
    ("distance_m", "expected"),
    [
        # d = r: 2 r^2 acos(1/2) - (r/2) sqrt(3) r = r^2 (2 pi / 3 - sqrt(3) / 2)
        (250.0, (2 * math.pi / 3 - math.sqrt(3) / 2) / math.pi),
        # d = 2r/sqrt(2): acos(1/sqrt 2) = pi/4 -> (pi/2 - 1) / pi
        (500.0 / math.sqrt(2), (math.pi / 2 - 1) / math.pi),
        (100.0, lens_fraction(100.0, R)),
    ],
)
def test_exact_values_computed_by_hand(distance_m: float, expected: float) -> None:
    assert fitness(distance_m, R, R) == pytest.approx(expected, rel=1e-9)


@given(st.floats(0, 700), st.floats(0, 700))
def test_symmetric_and_non_increasing_with_distance(a: float, b: float) -> None:
    near, far = min(a, b), max(a, b)
    assert fitness(-near, R, R) == pytest.approx(fitness(near, R, R))
    assert fitness(far, R, R) <= fitness(near, R, R) + 1e-12


@given(st.floats(-600, 600), st.floats(-600, 600))
def test_scan_fitness_is_symmetric_in_position(dn: float, de: float) -> None:
    targets = Targets(np.array([0.0]), np.array([0.0]), np.array([R]))
    a = scan_fitness(np.array([dn]), np.array([de]), targets, np.array([R]))
    b = scan_fitness(np.array([-de]), np.array([dn]), targets, np.array([R]))
    assert a[0] == pytest.approx(b[0], abs=1e-12)


def test_scan_fitness_takes_the_best_target_per_vehicle() -> None:
    targets = Targets(np.array([0.0, 2000.0]), np.array([0.0, 0.0]), np.array([R, R]))
    north = np.array([250.0, 2000.0, 1000.0])
    east = np.zeros(3)
    got = scan_fitness(north, east, targets, np.full(3, R))
    np.testing.assert_allclose(got, [lens_fraction(250.0, R), 1.0, 0.0], atol=1e-12)


def test_scan_fitness_with_per_vehicle_scan_radius() -> None:
    targets = Targets(np.array([0.0]), np.array([0.0]), np.array([R]))
    got = scan_fitness(np.zeros(2), np.zeros(2), targets, np.array([R, 125.0]))
    np.testing.assert_allclose(got, [1.0, 0.25], atol=1e-12)


@given(
    st.lists(
        st.tuples(st.floats(0, 900), st.floats(1, 400), st.floats(1, 400)), min_size=1, max_size=8
    )
)
def test_array_radii_give_what_each_pair_gives_alone(
    cases: list[tuple[float, float, float]],
) -> None:
    d, ra, rb = (np.array(column) for column in zip(*cases, strict=True))
    together = overlap_area_m2(d, ra, rb)
    alone = [float(overlap_area_m2(di, rai, rbi)) for di, rai, rbi in cases]
    np.testing.assert_allclose(together, alone, rtol=1e-12, atol=1e-9)
    assert np.all(together <= np.pi * np.minimum(ra, rb) ** 2 * (1 + 1e-12))
