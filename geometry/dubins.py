"""The path a line-of-sight guidance with a turn-rate limit flies through waypoints.

From a pose (position and heading) the vehicle turns toward the side the waypoint lies
on, on a circle of the turning radius, until the waypoint is dead ahead, then flies
straight: the Dubins path to a point with a free final heading, an arc and its tangent.
It switches to the next waypoint one acceptance radius short of this one, with the
tangent's heading. A waypoint inside the turning circle on its side (the guidance would
first fly straight past it), or nearer the tangent point than the acceptance radius, has
no such path. The `adaptive` search plans its paths with it.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from geometry.angles import wrap_pi_one
from geometry.compiled import kernel


@kernel
def dubins_leg(
    north_m: float,
    east_m: float,
    heading_rad: float,
    to_north_m: float,
    to_east_m: float,
    radius_m: float,
    acceptance_m: float,
) -> tuple[bool, float, float, float, float, float, float, float, float, float, float]:
    # The arc and tangent the guidance flies to a point (see the module docstring).
    # Returns (feasible, side (+1 right, -1 left), centre north/east, start angle of the
    # vehicle on the circle seen from its centre, arc swept (rad), tangent point
    # north/east, heading on the tangent, switch point north/east).
    bearing = math.atan2(to_east_m - east_m, to_north_m - north_m)
    side = 1.0 if wrap_pi_one(bearing - heading_rad) >= 0.0 else -1.0
    centre_n = north_m - side * radius_m * math.sin(heading_rad)
    centre_e = east_m + side * radius_m * math.cos(heading_rad)
    d_n, d_e = to_north_m - centre_n, to_east_m - centre_e
    d = math.hypot(d_n, d_e)
    nothing = (False, side, centre_n, centre_e, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if d <= radius_m:
        return nothing
    tangent_m = math.sqrt(d * d - radius_m * radius_m)
    if tangent_m < acceptance_m:
        return nothing
    theta_t = math.atan2(d_e, d_n) - side * math.acos(radius_m / d)
    theta_0 = heading_rad - side * 0.5 * math.pi
    arc = (side * (theta_t - theta_0)) % (2.0 * math.pi)
    if arc > 2.0 * math.pi - 1e-9:
        arc = 0.0
    heading_t = wrap_pi_one(theta_t + side * 0.5 * math.pi)
    tangent_n = centre_n + radius_m * math.cos(theta_t)
    tangent_e = centre_e + radius_m * math.sin(theta_t)
    switch_n = to_north_m - acceptance_m * math.cos(heading_t)
    switch_e = to_east_m - acceptance_m * math.sin(heading_t)
    return (True, side, centre_n, centre_e, theta_0, arc, tangent_n, tangent_e, heading_t,
            switch_n, switch_e)  # fmt: skip


@kernel
def sample_path(
    north_m: float,
    east_m: float,
    heading_rad: float,
    waypoints: NDArray[np.float64],
    radius_m: float,
    acceptance_m: float,
    step_m: float,
    out: NDArray[np.float64],
) -> tuple[int, float, bool, float, float, float]:
    # Samples of the path through `waypoints` (rows north, east) into `out`, about
    # `step_m` apart, the start and each leg's ends included. Returns (samples written,
    # length flown in metres, feasible, end pose north/east/heading).
    n = 0
    length_m = 0.0
    for k in range(waypoints.shape[0]):
        ok, side, c_n, c_e, theta_0, arc, t_n, t_e, psi, s_n, s_e = dubins_leg(
            north_m, east_m, heading_rad, waypoints[k, 0], waypoints[k, 1], radius_m,
            acceptance_m,
        )  # fmt: skip
        straight_m = math.hypot(s_n - t_n, s_e - t_e)
        n_arc = math.ceil(radius_m * arc / step_m)
        n_straight = max(1, math.ceil(straight_m / step_m))
        if not ok or n + n_arc + n_straight + 1 > out.shape[0]:
            return n, length_m, False, north_m, east_m, heading_rad
        for i in range(n_arc):
            theta = theta_0 + side * arc * i / n_arc
            out[n, 0] = c_n + radius_m * math.cos(theta)
            out[n, 1] = c_e + radius_m * math.sin(theta)
            n += 1
        for i in range(n_straight + 1):
            f = i / n_straight
            out[n, 0] = t_n + f * (s_n - t_n)
            out[n, 1] = t_e + f * (s_e - t_e)
            n += 1
        length_m += radius_m * arc + straight_m
        north_m, east_m, heading_rad = s_n, s_e, psi
    return n, length_m, True, north_m, east_m, heading_rad
