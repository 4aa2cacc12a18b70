"""Headless flight: step a fleet to the end of its routes and record what it did.

Pure: a fleet goes in, tracks (arrays) come out; writing them is
:mod:`simfleet.track_io`'s job and drawing them :mod:`simfleet.plot`'s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from geometry.angles import wrap_pi
from simfleet.sim import Fleet, WaypointReached
from simfleet.world import Obstacles

#: Columns of a track, in CSV order.
TRACK_COLUMNS = (
    "t_s",
    "north_m",
    "east_m",
    "alt_m",
    "u_mps",
    "v_mps",
    "psi_deg",
    "phi_deg",
    "theta_deg",
    "fitness",
    "alert",
    "heading_offset_deg",
)


@dataclass(frozen=True)
class Flight:
    """What a headless flight recorded.

    Attributes
    ----------
    tracks : ndarray, shape (samples, vehicles, len(TRACK_COLUMNS))
        One row per sample and vehicle; `alert` is 0 clear, 1 port, 2 starboard, 3 both.
    events : list of WaypointReached
        Every waypoint reached, in order.
    finished : bool
        True if every vehicle reached the end of its route before the time limit.
    obstacle_clearance_m : ndarray, shape (vehicles, obstacles)
        Closest approach of each vehicle to each obstacle's edge over the flight, checked
        at every step, metres; negative is a collision.
    """

    tracks: NDArray[np.float64]
    events: list[WaypointReached]
    finished: bool
    obstacle_clearance_m: NDArray[np.float64]

    def track(self, vehicle: int) -> NDArray[np.float64]:
        """One vehicle's samples, shape (samples, len(TRACK_COLUMNS))."""
        return self.tracks[:, vehicle, :]


def _sample(fleet: Fleet) -> NDArray[np.float64]:
    snap = fleet.snapshot()
    alert = snap.proximity.port_alert * 1.0 + snap.proximity.starboard_alert * 2.0
    att = np.degrees(snap.attitude_rad)
    return np.column_stack(
        (
            np.full(fleet.size, snap.time_s),
            snap.position_ned_m[:, 0],
            snap.position_ned_m[:, 1],
            -snap.position_ned_m[:, 2],
            snap.body_velocity_mps[:, 0],
            snap.body_velocity_mps[:, 1],
            np.degrees(wrap_pi(snap.attitude_rad[:, 2])),
            att[:, 0],
            att[:, 1],
            snap.fitness,
            alert,
            np.degrees(snap.heading_offset_rad),
        )
    )


def fly_routes(
    fleet: Fleet,
    time_limit_s: float,
    record_every_s: float = 1.0,
    linger_s: float = 0.0,
    progress: Callable[[float], None] | None = None,
    obstacles: Obstacles | None = None,
) -> Flight:
    """Step `fleet` until every route is finished (plus `linger_s`) or `time_limit_s`.

    Parameters
    ----------
    fleet : Fleet
        Routes already set.
    obstacles : Obstacles, optional
        The fleet's obstacles, to record each vehicle's closest approach at every step.
    time_limit_s : float
        Simulated seconds at most.
    record_every_s : float
        Sampling interval of the tracks, simulated seconds (rounded to whole steps).
    linger_s : float
        Simulated seconds to keep flying after the last route is finished.
    progress : callable, optional
        Called now and then with the simulated time, seconds.
    """
    every = max(1, round(record_every_s / fleet.control_dt_s))
    total = math.ceil(time_limit_s / fleet.control_dt_s)
    remaining = {v for v in range(fleet.size) if fleet.route(v)[1] < len(fleet.route(v)[0])}
    samples = [_sample(fleet)]
    events: list[WaypointReached] = []
    done_at: int | None = 0 if not remaining else None
    linger = round(linger_s / fleet.control_dt_s)
    report_every = max(1, total // 10)
    recorded = k = 0
    obstacles = obstacles or Obstacles()
    clearance_m = np.full((fleet.size, obstacles.radius_m.size), math.inf)

    def record_clearance() -> None:
        pos = fleet.state.position_ned_m
        gap = obstacles.clearance_m(fleet.time_s, pos[:, 0], pos[:, 1])
        np.minimum(clearance_m, gap, out=clearance_m)

    record_clearance()
    for k in range(1, total + 1):
        for event in fleet.step():
            events.append(event)
            if event.index == len(fleet.route(event.vehicle)[0]) - 1:
                remaining.discard(event.vehicle)
        if clearance_m.size:
            record_clearance()
        if done_at is None and not remaining:
            done_at = k
        if k % every == 0:
            samples.append(_sample(fleet))
            recorded = k
        if progress is not None and k % report_every == 0:
            progress(fleet.time_s)
        if done_at is not None and k >= done_at + linger:
            break
    if recorded != k:
        samples.append(_sample(fleet))
    return Flight(np.stack(samples), events, done_at is not None, clearance_m)
