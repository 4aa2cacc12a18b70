"""Baseline search patterns for comparison with the paper's: lawnmower and random."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.search.coverage import Coverage
from protocol.mission_file import Area

Point = tuple[float, float]


@dataclass
class _Lane:
    """A lane along north at ``east_m``: the points left to fly, in flying order (a lane
    not yet started may be flown either way)."""

    east_m: float
    points: list[Point]
    started: bool = False


class LawnmowerSearch:
    """Boustrophedon lanes along north, one sweep width apart, with lane skipping.

    The sweep width W = 2 (scan radius + target radius) is the width of ground a pass
    detects targets in (the fitness is positive once the scan circle touches the target),
    so lanes W apart leave no target centre undetected. The lanes are spread evenly over
    the east extent, the outer ones half a spacing in from the edges; their ends lie one
    acceptance radius beyond the north and south edges, so a vehicle that turns as soon
    as it is within the acceptance radius has passed the edge.

    The lanes are cut into contiguous strips, one per vehicle, handed out west to east in
    id order: the swarm starts abreast along east in id order
    (:meth:`protocol.mission_file.Swarm.start_ne`), and for points on a line the order-
    preserving assignment is the one of least total migration.

    A vehicle flies a lane from its end nearer the vehicle; to its first lane, coming from
    the side, it is led in by a quarter turn of the turning radius. From a lane's end it goes on
    with the nearest lane of its strip at least a turning diameter away (a U-turn to a
    nearer lane would be tighter than the turning circle), and comes back for the lanes
    it skipped; only when none is that far does it take the nearest. A vehicle whose
    strip is done takes the half of the largest strip left that lies away from where its
    owner is working. Lanes given back (a vehicle lost or turned pinpointer) resume from
    where the vehicle was last seen, and are taken over that way.

    Parameters
    ----------
    area : Area
        The search area.
    vehicle_ids : sequence of int
        The fleet, in the order the strips are handed out (west to east).
    lane_spacing_m : float
        Distance between neighbouring lanes, metres (the sweep width W).
    acceptance_radius_m : float
        Waypoint acceptance radius, metres.
    turn_radius_m : float
        The vehicles' turning radius, metres: lanes closer than twice it are not flown
        one after the other.
    """

    def __init__(
        self,
        area: Area,
        vehicle_ids: Sequence[int],
        lane_spacing_m: float,
        acceptance_radius_m: float,
        turn_radius_m: float,
    ) -> None:
        self._area = area
        self._turn_diameter_m = 2.0 * turn_radius_m
        width_m = area.east_m[1] - area.east_m[0]
        n_lanes = max(1, math.ceil(width_m / lane_spacing_m - 1e-9))
        south_m = area.north_m[0] - acceptance_radius_m
        north_m = area.north_m[1] + acceptance_radius_m
        lanes = [
            _Lane(float(east_m), [(south_m, float(east_m)), (north_m, float(east_m))])
            for east_m in area.east_m[0] + (np.arange(n_lanes) + 0.5) * width_m / n_lanes
        ]
        strips = np.array_split(np.arange(n_lanes), len(vehicle_ids))
        self._lanes: dict[int, list[_Lane]] = {
            v: [lanes[i] for i in strip] for v, strip in zip(vehicle_ids, strips, strict=True)
        }
        self._current: dict[int, deque[Point]] = {v: deque() for v in vehicle_ids}
        # The lane each vehicle flew last (its east), to pick a next lane it can turn into.
        self._last_east_m: dict[int, float] = {}

    def next_point(
        self, vehicle_id: int, from_north_m: float, from_east_m: float
    ) -> tuple[float, float] | None:
        """The next lane point, or None when every lane has been handed out."""
        current = self._current.setdefault(vehicle_id, deque())
        if not current:
            first = vehicle_id not in self._last_east_m
            lane = self._take_lane(vehicle_id, from_east_m)
            if lane is None:
                return None
            start = (from_north_m, from_east_m)
            points = lane.points
            if not lane.started:
                if math.dist(start, points[-1]) < math.dist(start, points[0]):
                    points = points[::-1]
                if first:
                    points = self._turn_in(start, points)
            current.extend(points)
            self._last_east_m[vehicle_id] = lane.east_m
        return current.popleft()

    def _turn_in(self, start: Point, points: list[Point]) -> list[Point]:
        """A first lane's points, led in by a quarter turn for a vehicle from the side.

        Flying at a lane's start from more than a turning radius to its side, a vehicle
        overshoots the turn onto the lane by about a radius and flies much of the lane off
        its line. Instead it heads for the point a radius to its side of the start, then
        for the point a radius along the lane, tracing the quarter circle between them.
        (From one lane's end to the next, the lane order keeps the U-turn wide enough.)
        """
        (start_n, east_m), (end_n, _) = points[0], points[-1]
        offset_m = start[1] - east_m
        along = math.copysign(1.0, end_n - start_n)
        ahead = (start[0] - start_n) * along > 0.0
        radius_m = 0.5 * self._turn_diameter_m
        if ahead or abs(offset_m) <= radius_m:
            return points
        side = (start_n, east_m + math.copysign(radius_m, offset_m))
        join = (start_n + along * radius_m, east_m)
        return [side, join, *points[1:]]

    def _take_lane(self, vehicle_id: int, from_east_m: float) -> _Lane | None:
        own = self._lanes.setdefault(vehicle_id, [])
        if not own:
            donor_id = max(self._lanes, key=lambda v: len(self._lanes[v]))
            donor = self._lanes[donor_id]
            if not donor:
                return None
            # The half away from where the donor works (or was last working).
            at_m = self._last_east_m.get(donor_id, donor[0].east_m)
            donor.sort(key=lambda lane: abs(lane.east_m - at_m))
            for _ in range(math.ceil(len(donor) / 2)):
                own.append(donor.pop())
        if vehicle_id in self._last_east_m:
            at_m = self._last_east_m[vehicle_id]
            wide = [lane for lane in own if abs(lane.east_m - at_m) >= self._turn_diameter_m]
            choice = min(wide or own, key=lambda lane: abs(lane.east_m - at_m))
        else:
            # The first lane: the nearest, where the vehicle comes from.
            choice = min(own, key=lambda lane: abs(lane.east_m - from_east_m))
        own.remove(choice)
        return choice

    def release(
        self,
        vehicle_id: int,
        points: Sequence[tuple[float, float]],
        last_position: tuple[float, float] | None,
    ) -> None:
        """Put the unflown rest of the vehicle's lane back into its strip."""
        rest = [*points, *self._current.pop(vehicle_id, deque())]
        if not rest:
            return
        if last_position is not None and self._area.contains(*last_position):
            rest.insert(0, last_position)
        east_m = self._last_east_m.get(vehicle_id, rest[-1][1])
        self._lanes.setdefault(vehicle_id, []).append(_Lane(east_m, rest, started=True))

    def exhausted(self) -> bool:
        """Whether every lane has been handed out."""
        return not any(self._lanes.values()) and not any(self._current.values())


class RandomSearch:
    """Uniformly random points in the area, no taboo.

    It has no notion of being done, so it counts as exhausted when the coverage says every
    chromosome grid point has been passed within the taboo radius, the same yardstick
    the paper's taboo list applies.

    Parameters
    ----------
    area : Area
        The search area.
    coverage : Coverage
        The searched area, shared with the strategy that records the readings.
    rng : numpy.random.Generator
        The strategy's seeded generator.
    """

    def __init__(self, area: Area, coverage: Coverage, rng: np.random.Generator) -> None:
        self._area = area
        self._coverage = coverage
        self._rng = rng

    def next_point(
        self, vehicle_id: int, from_north_m: float, from_east_m: float
    ) -> tuple[float, float] | None:
        """A uniformly random point of the area, or None once it is all searched."""
        if self.exhausted():
            return None
        return (
            float(self._rng.uniform(*self._area.north_m)),
            float(self._rng.uniform(*self._area.east_m)),
        )

    def release(
        self,
        vehicle_id: int,
        points: Sequence[tuple[float, float]],
        last_position: tuple[float, float] | None,
    ) -> None:
        """Nothing to give back: random points carry no bookkeeping."""

    def exhausted(self) -> bool:
        """Whether every grid point has been searched."""
        return bool(self._coverage.searched_codes().all())
