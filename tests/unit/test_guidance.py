"""Line of sight (paper Eqn 2), acceptance, the heading filter and the orbit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simfleet.guidance import (
    HeadingFilter,
    los_heading_rad,
    orbit_heading_rad,
    reachable_los_heading_rad,
    smooth_heading,
    within_acceptance,
)


@pytest.mark.parametrize(
    ("d_north", "d_east", "expected_deg"),
    [
        (100.0, 100.0, 45.0),  # NE quadrant
        (-100.0, 100.0, 135.0),  # SE
        (-100.0, -100.0, -135.0),  # SW
        (100.0, -100.0, -45.0),  # NW
        (0.0, 100.0, 90.0),
        (100.0, 0.0, 0.0),
    ],
)
def test_line_of_sight_in_every_quadrant(
    d_north: float, d_east: float, expected_deg: float
) -> None:
    got = los_heading_rad(1000.0, -500.0, 1000.0 + d_north, -500.0 + d_east)
    assert math.degrees(float(got)) == pytest.approx(expected_deg)


def test_line_of_sight_across_the_180_degree_seam() -> None:
    just_south_west = los_heading_rad(0.0, 0.0, -100.0, -1e-6)
    just_south_east = los_heading_rad(0.0, 0.0, -100.0, 1e-6)
    assert math.degrees(float(just_south_west)) == pytest.approx(-180.0, abs=1e-3)
    assert math.degrees(float(just_south_east)) == pytest.approx(180.0, abs=1e-3)


def test_smoothing_turns_the_short_way_across_the_seam() -> None:
    gain, max_step = HeadingFilter().per_step(0.2)
    filtered = np.array([math.radians(175.0)])
    command = np.array([math.radians(-175.0)])  # 10 deg to the right, across +-180
    out = smooth_heading(filtered, command, gain, max_step)
    assert out[0] > filtered[0]


def test_smoothing_is_first_order_and_rate_limited() -> None:
    hf = HeadingFilter(time_constant_s=3.0, rate_limit_radps=0.07)
    gain, max_step = hf.per_step(0.2)
    assert gain == pytest.approx(1 - math.exp(-0.2 / 3.0))
    small = smooth_heading(np.zeros(1), np.array([0.01]), gain, max_step)
    assert small[0] == pytest.approx(0.01 * gain)
    big = smooth_heading(np.zeros(1), np.array([math.pi / 2]), gain, max_step)
    assert big[0] == pytest.approx(0.07 * 0.2)
    # Held command: the filter converges on it without overshoot.
    state = np.zeros(1)
    history = []
    for _ in range(600):
        state = smooth_heading(state, np.array([math.pi / 2]), gain, max_step)
        history.append(state[0])
    assert max(history) <= math.pi / 2 + 1e-12
    assert history[-1] == pytest.approx(math.pi / 2, abs=1e-6)


def test_acceptance_radius_is_a_strict_horizontal_circle() -> None:
    inside = within_acceptance(
        np.array([0.0, 0.0, 150.0]), np.array([0.0, 199.0, 150.0]), 0.0, 0.0, 200.0
    )
    assert inside.tolist() == [True, True, False]


def test_orbit_heading_is_tangent_on_the_circle_and_turns_in_from_outside() -> None:
    # On the circle due north of the centre, clockwise: head east.
    on = orbit_heading_rad(800.0, 0.0, 0.0, 0.0, 800.0)
    assert math.degrees(float(on)) == pytest.approx(90.0)
    outside = orbit_heading_rad(3000.0, 0.0, 0.0, 0.0, 800.0)
    assert 90.0 < math.degrees(float(outside)) <= 180.0  # pointing back toward the circle
    inside = orbit_heading_rad(100.0, 0.0, 0.0, 0.0, 800.0)
    assert 0.0 <= math.degrees(float(inside)) < 90.0  # pointing out toward the circle


def test_a_waypoint_inside_the_turning_circle_is_approached_straight_on_first() -> None:
    # Heading north at the origin, turning radius 600 m: a point 300 m to starboard lies
    # inside the starboard turning circle (centre 600 m east) and cannot be reached by
    # turning now, so the command holds the heading; 2000 m to starboard it can.
    hold = reachable_los_heading_rad(0.0, 0.0, 0.0, 0.0, 300.0, 600.0)
    turn = reachable_los_heading_rad(0.0, 0.0, 0.0, 0.0, 2000.0, 600.0)
    assert float(hold) == 0.0
    assert float(turn) == pytest.approx(math.pi / 2)


def test_reachable_line_of_sight_is_plain_line_of_sight_far_away() -> None:
    rng = np.random.default_rng(3)
    north, east = rng.uniform(-5000, 5000, 50), rng.uniform(-5000, 5000, 50)
    psi = rng.uniform(-math.pi, math.pi, 50)
    far = np.hypot(north, east) > 1500.0
    got = reachable_los_heading_rad(0.0, 0.0, psi, north, east, 600.0)
    np.testing.assert_allclose(got[far], los_heading_rad(0.0, 0.0, north, east)[far])
