"""Guidance: where to point the nose (paper section 2.3).

Line of sight toward the current waypoint (paper Eqn 2, with atan2 so every
quadrant is right), the acceptance test, the orbit flown when there is no
route left (the Puma model cannot hover), and the first-order heading-command
smoothing filter with its turn-rate limit. All functions work on arrays, one
element per vehicle; angles are radians, north = 0, clockwise positive.

Each law is written once as a scalar function (``_los``, ``_orbit``,
``_smooth``); the fleet step (:mod:`simfleet.sim`) calls their compiled
kernels per vehicle and the array functions here are ufuncs of the same
definitions (:mod:`geometry.compiled`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from geometry.angles import wrap_pi_one
from geometry.compiled import kernel, ufunc

_F64_4 = "float64(float64, float64, float64, float64)"
_F64_6 = "float64(float64, float64, float64, float64, float64, float64)"


@dataclass(frozen=True)
class Waypoint:
    """One route item in the local NED frame.

    Attributes
    ----------
    north_m, east_m : float
        Position, metres from the mission origin.
    altitude_m : float or None
        Altitude above the origin, metres; None keeps the cruise altitude.
    acceptance_radius_m : float or None
        Reached inside this horizontal distance, metres; None uses the vehicle's default.
    """

    north_m: float
    east_m: float
    altitude_m: float | None = None
    acceptance_radius_m: float | None = None


def los_heading_rad(
    north_m: ArrayLike, east_m: ArrayLike, target_north_m: ArrayLike, target_east_m: ArrayLike
) -> NDArray[np.float64]:
    """Line-of-sight heading to the target, psi_c = atan2(d_east, d_north), in [-pi, pi]."""
    return np.asarray(_los_ufunc(north_m, east_m, target_north_m, target_east_m))


def _los(north_m: float, east_m: float, target_north_m: float, target_east_m: float) -> float:
    return math.atan2(target_east_m - east_m, target_north_m - north_m)


los_kernel = kernel(_los)
_los_ufunc = ufunc(_F64_4, _los)


#: The turning circle assumed for reachability is this much wider than
#: speed / turn-rate limit: the heading filter's lag opens the turn.
TURN_RADIUS_MARGIN = 1.2


def reachable_los_heading_rad(
    north_m: ArrayLike,
    east_m: ArrayLike,
    psi_rad: ArrayLike,
    target_north_m: ArrayLike,
    target_east_m: ArrayLike,
    turn_radius_m: ArrayLike,
) -> NDArray[np.float64]:
    """Line of sight, but straight on while the target cannot be reached by turning.

    A vehicle that turns no tighter than `turn_radius_m` can never reach a
    point inside the turning circle on the side it would turn to: pure line
    of sight then circles that point for ever (a waypoint 300 m abeam of a
    Puma turning on a 600 m radius). Holding the heading until the point
    leaves that circle, then turning, reaches it.
    """
    return np.asarray(
        _reachable_los_ufunc(north_m, east_m, psi_rad, target_north_m, target_east_m, turn_radius_m)
    )


def _reachable_los(
    north_m: float,
    east_m: float,
    psi_rad: float,
    target_north_m: float,
    target_east_m: float,
    turn_radius_m: float,
) -> float:
    los = los_kernel(north_m, east_m, target_north_m, target_east_m)
    d_north, d_east = target_north_m - north_m, target_east_m - east_m
    if d_north * d_north + d_east * d_east >= 4.0 * turn_radius_m * turn_radius_m:
        return los  # farther than the circle's diameter: outside it whatever the side
    side = 1.0 if wrap_pi_one(los - psi_rad) >= 0.0 else -1.0
    centre_bearing = psi_rad + side * 0.5 * math.pi
    to_north = d_north - turn_radius_m * math.cos(centre_bearing)
    to_east = d_east - turn_radius_m * math.sin(centre_bearing)
    if to_north * to_north + to_east * to_east < turn_radius_m * turn_radius_m:
        return psi_rad
    return los


reachable_los_kernel = kernel(_reachable_los)
_reachable_los_ufunc = ufunc(_F64_6, _reachable_los)


def within_acceptance(
    north_m: ArrayLike,
    east_m: ArrayLike,
    target_north_m: ArrayLike,
    target_east_m: ArrayLike,
    acceptance_radius_m: ArrayLike,
) -> NDArray[np.bool_]:
    """True where the horizontal distance to the target is inside the acceptance radius."""
    return np.asarray(
        _within_ufunc(north_m, east_m, target_north_m, target_east_m, acceptance_radius_m)
    )


def _within(
    north_m: float,
    east_m: float,
    target_north_m: float,
    target_east_m: float,
    acceptance_radius_m: float,
) -> bool:
    d_north = target_north_m - north_m
    d_east = target_east_m - east_m
    return d_north * d_north + d_east * d_east < acceptance_radius_m * acceptance_radius_m


_within_ufunc = ufunc("boolean(float64, float64, float64, float64, float64)", _within)


def orbit_heading_rad(
    north_m: ArrayLike,
    east_m: ArrayLike,
    centre_north_m: ArrayLike,
    centre_east_m: ArrayLike,
    radius_m: ArrayLike,
    lag_m: ArrayLike = 0.0,
) -> NDArray[np.float64]:
    """Heading that converges on a clockwise circle around the centre (a vector field).

    On the circle the command is the tangent; outside it turns up to 90 deg
    inward, inside up to 90 deg outward, blending over about half a radius.
    `lag_m` is the distance flown in the heading filter's lag time (speed x
    lag, metres): the command leads by ``lag_m / radius_m`` rad, the filter's
    steady lag on the circle, so the vehicle settles on the circle (without
    it, 59 m outside at trim speed and a 3 s filter, whatever the radius).
    """
    return np.asarray(_orbit_ufunc(north_m, east_m, centre_north_m, centre_east_m, radius_m, lag_m))


def _orbit(
    north_m: float,
    east_m: float,
    centre_north_m: float,
    centre_east_m: float,
    radius_m: float,
    lag_m: float,
) -> float:
    d_north = north_m - centre_north_m
    d_east = east_m - centre_east_m
    bearing_from_centre = math.atan2(d_east, d_north)
    distance = math.hypot(d_north, d_east)
    return wrap_pi_one(
        bearing_from_centre
        + 0.5 * math.pi
        + math.atan(2.0 * (distance - radius_m) / radius_m)
        + lag_m / radius_m
    )


orbit_kernel = kernel(_orbit)
_orbit_ufunc = ufunc(_F64_6, _orbit)


@dataclass(frozen=True)
class HeadingFilter:
    """First-order smoothing of the heading command, with a turn-rate limit.

    Attributes
    ----------
    time_constant_s : float
        Time constant of the first-order lag, seconds.
    rate_limit_radps : float
        Largest rate of change of the smoothed command, rad/s. The coordinated
        bank needed is atan(V r / g): 0.07 rad/s at 42 m/s is about 17 deg.
        The 3 s lag with a 0.07 rad/s limit turns 90 deg in about 25 s with a
        bank of at most about 21 deg.
    avoidance_rate_limit_radps : float
        The turn-rate limit while a proximity alert is active, rad/s: 0.1 rad/s
        (a coordinated bank of about 23 deg) turns on a 420 m radius instead
        of 600 m, which an obstacle first seen 300 m ahead needs.
    """

    time_constant_s: float = 3.0
    rate_limit_radps: float = 0.07
    avoidance_rate_limit_radps: float = 0.1

    def per_step(self, dt_s: float) -> tuple[float, float]:
        """(gain, largest step in rad) of the filter discretised at `dt_s` seconds.

        The lag is discretised exactly for a command held over the step.
        """
        return 1.0 - math.exp(-dt_s / self.time_constant_s), self.rate_limit_radps * dt_s


def smooth_heading(
    filtered_rad: NDArray[np.float64],
    command_rad: NDArray[np.float64],
    gain: ArrayLike,
    max_step_rad: ArrayLike,
) -> NDArray[np.float64]:
    """Advance the smoothed heading command by one control period.

    `gain` and `max_step_rad` come from :meth:`HeadingFilter.per_step`,
    scalars or one per vehicle. The error is taken the short way round, so a
    command across +-180 deg turns the nearer way. Like the model's psi, the
    result is continuous, not wrapped: compare it with psi through
    :func:`geometry.angles.wrap_pi`.
    """
    return np.asarray(_smooth_ufunc(filtered_rad, command_rad, gain, max_step_rad))


def _smooth(filtered_rad: float, command_rad: float, gain: float, max_step_rad: float) -> float:
    step = gain * wrap_pi_one(command_rad - filtered_rad)
    return filtered_rad + min(max(step, -max_step_rad), max_step_rad)


smooth_kernel = kernel(_smooth)
_smooth_ufunc = ufunc(_F64_4, _smooth)
