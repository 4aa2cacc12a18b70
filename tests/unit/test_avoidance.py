"""Reactive avoidance: the offset rule, the paper's Fig. 6 and a moving obstacle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simfleet.avoidance import heading_offset_rad
from simfleet.guidance import Waypoint
from simfleet.model import discretise, puma_model
from simfleet.puma_data import load_puma_tables
from simfleet.sensors import ProximityReading
from simfleet.sim import (
    DEFAULT_CONTROL_DT_S,
    DEFAULT_PHYSICS_SUBSTEPS,
    Fleet,
    StartPose,
    VehicleConfig,
)
from simfleet.world import Obstacles, World

INF = math.inf


def reading(port: float, starboard: float) -> ProximityReading:
    return ProximityReading(
        np.array([port]), np.array([starboard]), any_alert=math.isfinite(min(port, starboard))
    )


@pytest.mark.parametrize(
    ("port", "starboard", "expected_deg"),
    [
        (INF, INF, 0.0),
        (INF, 120.0, -90.0),  # obstacle to starboard -> turn port
        (120.0, INF, 90.0),  # obstacle to port -> turn starboard
        (150.0, 100.0, -90.0),  # both: away from the nearer edge
        (100.0, 150.0, 90.0),
        (100.0, 100.0, 90.0),  # dead ahead: turn starboard, as the rules of the air say
    ],
)
def test_offset_rule(port: float, starboard: float, expected_deg: float) -> None:
    assert math.degrees(heading_offset_rad(reading(port, starboard))[0]) == expected_deg


@pytest.fixture(scope="module")
def dm():
    return discretise(
        puma_model(load_puma_tables()), DEFAULT_CONTROL_DT_S, DEFAULT_PHYSICS_SUBSTEPS
    )


def fly(dm, obstacles: Obstacles, route, start: StartPose, avoidance: bool, seconds: float):
    fleet = Fleet(
        dm,
        World(obstacles=obstacles),
        [start],
        VehicleConfig(avoidance_enabled=avoidance),
        np.random.default_rng(0),
    )
    fleet.set_route(0, route)
    clearance = INF
    reached = []
    for _ in range(round(seconds / fleet.control_dt_s)):
        reached += [e.index for e in fleet.step()]
        cn, ce = obstacles.centres_at(fleet.time_s)
        n, e = fleet.state.position_ned_m[0, :2]
        clearance = min(clearance, float(np.min(np.hypot(cn - n, ce - e) - obstacles.radius_m)))
    return clearance, reached


FIG6_OBSTACLE = Obstacles(
    np.array([1500.0]), np.array([0.0]), np.array([50.0]), np.zeros(1), np.zeros(1)
)
FIG6_ROUTE = [Waypoint(0.0, 0.0), Waypoint(3000.0, 0.0), Waypoint(3000.0, 2500.0)]
FIG6_START = StartPose(-500.0, 0.0, 1228.65, 0.0)


def test_fig6_without_avoidance_the_path_passes_through_the_obstacle(dm) -> None:
    clearance, reached = fly(dm, FIG6_OBSTACLE, FIG6_ROUTE, FIG6_START, False, 150.0)
    assert clearance < -40.0  # straight through, within 10 m of its centre
    assert reached[:2] == [0, 1]


def test_fig6_with_avoidance_the_path_clears_it_and_reaches_the_next_waypoint(dm) -> None:
    # The detour (turn away, hold the avoidance heading until the obstacle is abeam)
    # reaches the third waypoint about 153 s in.
    clearance, reached = fly(dm, FIG6_OBSTACLE, FIG6_ROUTE, FIG6_START, True, 180.0)
    assert clearance > 0.0
    assert reached[:3] == [0, 1, 2]


def test_a_moving_obstacle_crossing_the_path_is_avoided(dm) -> None:
    # A flock of birds crossing from the east at 8 m/s, timed to meet the vehicle
    # at (1500, 0) if nobody reacted: the vehicle gets there after 2000 m / 42 m/s.
    meet_s = 2000.0 / 42.08
    birds = Obstacles(
        np.array([1500.0]),
        np.array([8.0 * meet_s]),
        np.array([40.0]),
        np.zeros(1),
        np.array([-8.0]),
    )
    blind, _ = fly(dm, birds, FIG6_ROUTE[:2], FIG6_START, False, 80.0)
    assert blind < 0.0
    clearance, reached = fly(dm, birds, FIG6_ROUTE[:2], FIG6_START, True, 120.0)
    assert clearance > 0.0
    assert reached[:2] == [0, 1]
