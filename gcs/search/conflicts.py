"""Conflict probe: which two vehicles are about to pass too close, from positions and plans.

Air traffic control's short-term conflict alert (and the conflict detection and
resolution of Kuchar and Yang, 2000): project each vehicle along its present
ground velocity, find each pair's closest point of approach (CPA), and call a
conflict when it falls within a look-ahead horizon and nearer than a minimum
distance. The station knows only the positions its vehicles report, so the
velocity is the displacement between two reports about a second apart.

Where the search pattern knows a vehicle's plan (its *intent*: where its planned path
puts it every :data:`INTENT_STEP_S` over the horizon, from where it is), the vehicle is
projected along that instead of straight on, as a flight management system's
trajectory-based probe does: a vehicle about to turn away is no threat, and one about to
turn toward another is, long before straight lines show it. A pair with an intent is
checked on both projections sampled at that step (the closest approach of the
piecewise-linear relative path); a pair without keeps the straight-line rule.

The resolution is the rules of the air's for aircraft meeting head on: both
turn right (a detour point ahead and to the right of each); two vehicles
crossing both turning right also open the distance, since each swings away
from the other's track. A pair with an intent is resolved by one of them turning
away from the other instead (:meth:`ConflictProbe.turn_side`; the swarm search picks
which): both turning right keeps vehicles flying abreast abreast. This module only
detects, places the detour and says when the encounter is over; the swarm search
inserts the detour at the head of the vehicle's plan, ahead of what it was doing, and
drops it once the vehicle is clear (a pinpoint pass is then flown a little later:
passes offset in time).

Two vehicles on different altitude layers (:mod:`gcs.layers`) are never in conflict once
both have had the time to climb or descend to their layers from their first report (with
a slack for a first mission a lossy link delays): a
layer apart, their tracks can cross without them coming within the separation goal, and a
detour then only costs search time (three pinpointers crossing the same estimate turned
each other away for minutes). Vehicles that share a layer are probed as ever.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gcs.search.config import CLIMB_RATE_MPS

#: Look-ahead over which a CPA counts, seconds. Two Pumas head on close at 84 m/s:
#: 20 s is 1.7 km, time for a right turn through the 3 s heading lag to open them
#: by a few hundred metres.
HORIZON_S = 30.0
#: A CPA nearer than this (horizontal, metres) is a conflict.
CONFLICT_M = 300.0
#: Distance to the detour point, metres, and its angle right of the track. Ahead
#: and to the right, well outside the turning circle the vehicle's guidance assumes
#: (720 m), so the vehicle turns right toward it at once (a point inside that
#: circle is flown straight at until it leaves it).
DETOUR_M = 1500.0
DETOUR_ANGLE_RAD = math.radians(45.0)
#: A detour is over once no other vehicle's CPA within the horizon is nearer than
#: this many times :data:`CONFLICT_M` (hysteresis: turning back must not make a new
#: conflict at once).
CLEAR_FACTOR = 2.0
#: Slack on the time a vehicle takes to reach its layer, seconds: its climb starts when
#: its first mission arrives, which a lossy link delays (each lost message of the upload
#: costs a 1.5 s timeout), not at its first report.
LAYER_SLACK_S = 30.0
#: Least interval between two velocity samples, seconds.
SAMPLE_S = 1.0
#: An intent gives a vehicle's position every this many seconds from its last report,
#: over :data:`HORIZON_S`.
INTENT_STEP_S = 1.0
INTENT_SAMPLES = round(HORIZON_S / INTENT_STEP_S) + 1


@dataclass(frozen=True)
class Track:
    """A vehicle's last position and ground velocity (north/east, metres and m/s)."""

    north_m: float
    east_m: float
    velocity_north_mps: float
    velocity_east_mps: float

    def projected(self) -> NDArray[np.float64]:
        """Positions flown straight on, every INTENT_STEP_S over the horizon (rows north,
        east; INTENT_SAMPLES of them, the first now)."""
        t_s = INTENT_STEP_S * np.arange(INTENT_SAMPLES)
        north_m = self.north_m + self.velocity_north_mps * t_s
        return np.stack([north_m, self.east_m + self.velocity_east_mps * t_s], axis=1)

    def detour(self, side: int = 1) -> tuple[float, float]:
        """The detour point: :data:`DETOUR_M` ahead, :data:`DETOUR_ANGLE_RAD` right of track
        (left for `side` -1)."""
        heading = (
            math.atan2(self.velocity_east_mps, self.velocity_north_mps) + side * DETOUR_ANGLE_RAD
        )
        return (
            self.north_m + DETOUR_M * math.cos(heading),
            self.east_m + DETOUR_M * math.sin(heading),
        )


def closest_approach(a: Track, b: Track) -> tuple[float, float]:
    """(time_s, distance_m) of the closest approach of two tracks flown straight on.

    The time is clamped at 0: tracks that are already opening have their CPA now.
    """
    rn, re = b.north_m - a.north_m, b.east_m - a.east_m
    vn, ve = b.velocity_north_mps - a.velocity_north_mps, b.velocity_east_mps - a.velocity_east_mps
    v_sq = vn * vn + ve * ve
    t = 0.0 if v_sq == 0.0 else max(0.0, -(rn * vn + re * ve) / v_sq)
    return t, math.hypot(rn + vn * t, re + ve * t)


def closest_approach_along(a: NDArray[np.float64], b: NDArray[np.float64]) -> tuple[float, float]:
    """(time_s, distance_m) of the closest approach of two projected paths (rows: positions
    every INTENT_STEP_S from now), each straight between its samples."""
    t_s, miss = _miss_along(a, b)
    return t_s, float(np.hypot(*miss))


def _miss_along(
    a: NDArray[np.float64], b: NDArray[np.float64]
) -> tuple[float, NDArray[np.float64]]:
    # The closest approach's time and b's position relative to a's then (north, east).
    rel = b - a
    p, d = rel[:-1], np.diff(rel, axis=0)
    d_sq = np.einsum("ij,ij->i", d, d)
    # Where along each step the relative position is nearest the origin (0 for no motion).
    f = np.clip(-np.einsum("ij,ij->i", p, d) / np.where(d_sq > 0.0, d_sq, 1.0), 0.0, 1.0)
    nearest = p + f[:, None] * d
    k = int(np.argmin(np.hypot(*nearest.T)))
    return float((k + f[k]) * INTENT_STEP_S), nearest[k]


class ConflictProbe:
    """Tracks from position reports; the pairs in conflict (see the module docstring).

    Parameters
    ----------
    layers_m : mapping of int to float, optional
        Each vehicle's altitude layer, metres above the mission altitude; a vehicle not
        in it (or no mapping) shares one layer with every other.
    climb_rate_mps : float
        The vertical speed the vehicles change layer at, m/s: a vehicle is taken to be
        on its layer ``abs(layer) / climb_rate_mps`` plus :data:`LAYER_SLACK_S` seconds
        after its first report.
    """

    def __init__(
        self, layers_m: Mapping[int, float] | None = None, climb_rate_mps: float = CLIMB_RATE_MPS
    ) -> None:
        self._layers_m = dict(layers_m or {})
        self._climb_rate_mps = climb_rate_mps
        self._sample: dict[int, tuple[float, float, float]] = {}
        self._tracks: dict[int, Track] = {}
        #: First and latest report of each vehicle, seconds (kept when it is lost: it
        #: flies on at its layer).
        self._first_s: dict[int, float] = {}
        self._latest_s: dict[int, float] = {}

    def report(self, vehicle_id: int, now_s: float, north_m: float, east_m: float) -> None:
        """A position report; the velocity is updated once a second has passed."""
        self._first_s.setdefault(vehicle_id, now_s)
        self._latest_s[vehicle_id] = now_s
        last = self._sample.get(vehicle_id)
        if last is None:
            self._sample[vehicle_id] = (now_s, north_m, east_m)
            return
        dt = now_s - last[0]
        if dt < SAMPLE_S:
            return
        self._tracks[vehicle_id] = Track(
            north_m, east_m, (north_m - last[1]) / dt, (east_m - last[2]) / dt
        )
        self._sample[vehicle_id] = (now_s, north_m, east_m)

    def track(self, vehicle_id: int) -> Track | None:
        """The vehicle's latest track, None before two reports."""
        return self._tracks.get(vehicle_id)

    def forget(self, vehicle_id: int) -> None:
        """Drop a vehicle (lost): it no longer counts in conflicts."""
        self._sample.pop(vehicle_id, None)
        self._tracks.pop(vehicle_id, None)

    def clear(
        self, vehicle_id: int, intents: Mapping[int, NDArray[np.float64]] | None = None
    ) -> bool:
        """Whether no other vehicle's CPA within the horizon is under CLEAR_FACTOR x CONFLICT_M."""
        if vehicle_id not in self._tracks:
            return True
        for other in self._tracks:
            if other == vehicle_id or self.layered_apart(vehicle_id, other):
                continue
            t, d = self._approach(vehicle_id, other, intents or {})
            if 0.0 < t <= HORIZON_S and d < CLEAR_FACTOR * CONFLICT_M:
                return False
        return True

    def conflicts(
        self, intents: Mapping[int, NDArray[np.float64]] | None = None
    ) -> list[tuple[int, int]]:
        """Pairs (lower id first) now farther apart than :data:`CONFLICT_M` whose CPA within
        :data:`HORIZON_S` is nearer, each vehicle projected along its intent where
        `intents` has one (positions every INTENT_STEP_S from its last report), else
        straight on. Vehicles already that close (a swarm starting abreast) are left to
        their proximity sensors: a detour there only turns one into its other
        neighbour."""
        ids = sorted(self._tracks)
        pairs = []
        for k, a in enumerate(ids):
            for b in ids[k + 1 :]:
                if self.layered_apart(a, b):
                    continue
                ta, tb = self._tracks[a], self._tracks[b]
                t, d = self._approach(a, b, intents or {})
                now_m = math.hypot(tb.north_m - ta.north_m, tb.east_m - ta.east_m)
                if 0.0 < t <= HORIZON_S and d < CONFLICT_M <= now_m:
                    pairs.append((a, b))
        return pairs

    def layered_apart(self, a: int, b: int) -> bool:
        """Whether vehicles `a` and `b` fly different layers and both have reached theirs."""
        layer_a, layer_b = self._layers_m.get(a), self._layers_m.get(b)
        if layer_a is None or layer_b is None or layer_a == layer_b:
            return False
        return all(
            self._latest_s[v] - self._first_s[v]
            >= abs(layer_m) / self._climb_rate_mps + LAYER_SLACK_S
            for v, layer_m in ((a, layer_a), (b, layer_b))
        )

    def turn_side(
        self, vehicle_id: int, other: int, intents: Mapping[int, NDArray[np.float64]]
    ) -> int:
        """Which way the vehicle turns away from `other`: 1 (right) or -1 (left).

        Toward the side its closest approach would pass the other on (both projected along
        their intents where given, else straight on): along the miss vector, as in
        Bilimoria's geometric resolution, so that the miss distance opens. Dead on, right.
        """
        own = self._tracks[vehicle_id]
        _, rel = _miss_along(self._path(vehicle_id, intents), self._path(other, intents))
        # The miss vector (from the other to this one, -rel) against this one's right,
        # (-v_east, v_north).
        away = own.velocity_east_mps * rel[0] - own.velocity_north_mps * rel[1]
        return -1 if away < 0.0 else 1

    def _approach(
        self, a: int, b: int, intents: Mapping[int, NDArray[np.float64]]
    ) -> tuple[float, float]:
        if a not in intents and b not in intents:
            return closest_approach(self._tracks[a], self._tracks[b])
        return closest_approach_along(self._path(a, intents), self._path(b, intents))

    def _path(
        self, vehicle_id: int, intents: Mapping[int, NDArray[np.float64]]
    ) -> NDArray[np.float64]:
        # Where the vehicle is projected every INTENT_STEP_S: along its intent, else
        # straight on.
        intent = intents.get(vehicle_id)
        return self._tracks[vehicle_id].projected() if intent is None else intent
