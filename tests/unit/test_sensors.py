"""Proximity sensors: port and starboard sectors that see the edge of obstacle circles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simfleet.sensors import SECTOR_HALF_ANGLE_RAD, proximity
from simfleet.world import Obstacles


def obstacle(north_m: float, east_m: float, radius_m: float, vn: float = 0.0, ve: float = 0.0):
    return Obstacles(
        np.array([north_m]),
        np.array([east_m]),
        np.array([radius_m]),
        np.array([vn]),
        np.array([ve]),
    )


def read(obs: Obstacles, psi_deg: float = 0.0, time_s: float = 0.0, range_m: float = 300.0):
    return proximity(
        np.zeros(1),
        np.zeros(1),
        np.array([math.radians(psi_deg)]),
        obs,
        time_s,
        np.array([range_m]),
    )


def test_dead_ahead_is_seen_by_both_sectors_at_the_edge_distance() -> None:
    r = read(obstacle(250.0, 0.0, 50.0))
    assert r.port_alert[0] and r.starboard_alert[0]
    assert r.port_range_m[0] == pytest.approx(200.0)
    assert r.starboard_range_m[0] == pytest.approx(200.0)


def test_an_obstacle_to_starboard_is_nearer_in_the_starboard_sector() -> None:
    r = read(obstacle(200.0, 60.0, 30.0))
    d = math.hypot(200.0, 60.0)
    assert r.starboard_range_m[0] == pytest.approx(d - 30.0)
    # Its edge reaches across the nose into the port sector only if the circle
    # crosses the nose ray; this one does not.
    assert not r.port_alert[0]


def test_a_circle_straddling_the_nose_is_seen_by_port_along_the_nose_ray() -> None:
    r = read(obstacle(200.0, 20.0, 50.0))
    d = math.hypot(200.0, 20.0)
    assert r.starboard_range_m[0] == pytest.approx(d - 50.0)
    # Nose ray meets the circle at north = 200 - sqrt(50^2 - 20^2).
    assert r.port_range_m[0] == pytest.approx(200.0 - math.sqrt(50.0**2 - 20.0**2))


def test_range_is_to_the_edge_not_the_centre() -> None:
    assert read(obstacle(340.0, 0.0, 50.0)).starboard_alert[0]  # edge at 290 m
    assert not read(obstacle(360.0, 0.0, 50.0)).starboard_alert[0]  # edge at 310 m


def test_behind_and_abeam_outside_the_sectors_are_not_seen() -> None:
    assert not read(obstacle(-100.0, 0.0, 20.0)).starboard_alert[0]
    beyond = SECTOR_HALF_ANGLE_RAD + math.radians(20.0)
    n, e = 150.0 * math.cos(beyond), 150.0 * math.sin(beyond)
    r = read(obstacle(n, e, 20.0))
    assert not r.port_alert[0] and not r.starboard_alert[0]


def test_sectors_turn_with_the_heading() -> None:
    # Obstacle due east; heading north-west it is behind the beam (unseen), heading
    # east it is ahead.
    obs = obstacle(0.0, 200.0, 30.0)
    assert not read(obs, psi_deg=-45.0).starboard_alert[0]
    heading_east = read(obs, psi_deg=90.0)
    assert heading_east.port_alert[0] and heading_east.starboard_alert[0]
    # Heading north-east (45 deg) it is 45 deg to port.
    ne = read(obs, psi_deg=135.0)
    assert ne.port_alert[0] and not ne.starboard_alert[0]


def test_moving_obstacle_is_sensed_where_it_is_now() -> None:
    obs = obstacle(200.0, 1000.0, 30.0, ve=-10.0)
    assert not read(obs, time_s=0.0).starboard_alert[0]
    assert read(obs, time_s=100.0).starboard_alert[0]  # centre now at (200, 0)


def test_inside_an_obstacle_both_sectors_read_zero() -> None:
    r = read(obstacle(5.0, 5.0, 30.0))
    assert r.port_range_m[0] == 0.0 and r.starboard_range_m[0] == 0.0


def test_many_vehicles_and_obstacles_at_once() -> None:
    obs = Obstacles(
        np.array([250.0, 0.0]),
        np.array([0.0, 250.0]),
        np.array([50.0, 50.0]),
        np.zeros(2),
        np.zeros(2),
    )
    r = proximity(
        np.zeros(3), np.zeros(3), np.radians([0.0, 90.0, 180.0]), obs, 0.0, np.full(3, 300.0)
    )
    assert r.starboard_alert.tolist() == [True, True, False]
    assert r.any_alert
