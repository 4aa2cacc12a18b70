"""Baseline search patterns for comparison with the paper's: lawnmower and random."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np

from gcs.search.coverage import Coverage
from protocol.mission_file import Area

Point = tuple[float, float]


class LawnmowerSearch:
    """Boustrophedon lanes along north, spaced at most 2 scan radii apart across east.

    The lanes are spread evenly over the east extent (the outer ones one half spacing in
    from the edges, so the scan circles tile the width). Their ends lie one acceptance
    radius beyond the north and south edges, so a vehicle that turns as soon as it is
    within the acceptance radius has scanned right up to the edge.
    The area is split into contiguous strips of lanes, one strip per vehicle. Each lane
    is flown from its end nearer the vehicle, which makes the pattern boustrophedon. A
    vehicle whose strip is done takes the farther half of the largest strip left; lanes
    given back (a vehicle lost or turned pinpointer) resume from where the vehicle was
    last seen.

    Parameters
    ----------
    area : Area
        The search area.
    vehicle_ids : sequence of int
        The fleet, in the order the strips are handed out (west to east).
    scan_radius_m : float
        Radius of the scan circle, metres; lanes are at most twice that apart.
    acceptance_radius_m : float
        Waypoint acceptance radius, metres.
    """

    def __init__(
        self,
        area: Area,
        vehicle_ids: Sequence[int],
        scan_radius_m: float,
        acceptance_radius_m: float,
    ) -> None:
        self._area = area
        width_m = area.east_m[1] - area.east_m[0]
        n_lanes = max(1, math.ceil(width_m / (2.0 * scan_radius_m)))
        lanes: list[list[Point]] = [
            [
                (area.north_m[0] - acceptance_radius_m, east_m),
                (area.north_m[1] + acceptance_radius_m, east_m),
            ]
            for east_m in area.east_m[0] + (np.arange(n_lanes) + 0.5) * width_m / n_lanes
        ]
        strips = np.array_split(np.arange(n_lanes), len(vehicle_ids))
        self._lanes: dict[int, deque[list[Point]]] = {
            v: deque(lanes[i] for i in strip) for v, strip in zip(vehicle_ids, strips, strict=True)
        }
        self._current: dict[int, deque[Point]] = {v: deque() for v in vehicle_ids}

    def next_point(
        self, vehicle_id: int, from_north_m: float, from_east_m: float
    ) -> tuple[float, float] | None:
        """The next lane point, or None when every lane has been handed out."""
        current = self._current.setdefault(vehicle_id, deque())
        if not current:
            lane = self._take_lane(vehicle_id)
            if lane is None:
                return None
            start = (from_north_m, from_east_m)
            if math.dist(start, lane[-1]) < math.dist(start, lane[0]):
                lane = lane[::-1]
            current.extend(lane)
        return current.popleft()

    def _take_lane(self, vehicle_id: int) -> list[Point] | None:
        own = self._lanes.setdefault(vehicle_id, deque())
        if not own:
            donor = max(self._lanes.values(), key=len)
            if not donor:
                return None
            # The farther half of a strip lies away from where its owner is working.
            for _ in range(math.ceil(len(donor) / 2)):
                own.appendleft(donor.pop())
        return own.popleft()

    def release(
        self,
        vehicle_id: int,
        points: Sequence[tuple[float, float]],
        last_position: tuple[float, float] | None,
    ) -> None:
        """Put the unflown rest of the vehicle's lane back at the head of its strip."""
        rest = [*points, *self._current.pop(vehicle_id, deque())]
        if not rest:
            return
        if last_position is not None and self._area.contains(*last_position):
            rest.insert(0, last_position)
        self._lanes.setdefault(vehicle_id, deque()).appendleft(rest)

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
