"""`adaptive`: an evolutionary search whose fitness is new ground per second of flyable path.

Where a searching vehicle goes next is chosen by a small evolutionary algorithm, one
population per vehicle. A chromosome is :data:`HORIZON` waypoints (real-coded: north and
east in metres). Its fitness is the ground it newly searches per second of flight along
the path the vehicle really flies through those waypoints, from where its plan ends:

- **The path** is what the vehicle's line-of-sight guidance flies with its turn-rate
  limit: from the pose (position and heading) it turns toward the side the waypoint lies
  on, on a circle of the turning radius, until the waypoint is dead ahead, then flies
  straight (a Dubins path to a point with a free final heading: an arc and its tangent).
  The leg ends where the vehicle switches to the next waypoint, one acceptance radius
  short of this one, with the tangent's heading, and the next leg starts there. The
  turning radius is ``speed / turn-rate limit`` (601 m for the Puma) times the guidance's
  margin for the heading filter's lag (1.2: 721 m), so a planned turn is never tighter
  than the vehicle can fly. A waypoint inside the turning circle on its side (the
  guidance would first fly straight past it), or nearer the tangent point than the
  acceptance radius, makes the chromosome infeasible.
- **Searched ground** is kept for where a target's *centre* can still be, on the cells
  of the coverage raster (:mod:`gcs.search.coverage`, 50 m for the paper's sensor): a
  cell is cleared once its centre lies within the detection range ``scan radius +
  target radius`` (500 m) of a reading, because a target centred there would have given
  that reading a positive fitness. It is the coverage raster's rule (a cell's centre
  inside a disk round a reading) with the disk a target's centre must be in to be seen;
  the swath a vehicle clears is therefore W = 2 (scan radius + target radius), the W of
  the campaign's T*.
- **Teammates' plans** count as searched: every leg a vehicle has been given and not yet
  flown (its own included) is drawn on a second raster of counts, and a cell under a
  planned leg is worth nothing to a candidate. A leg is taken off once its waypoint is
  reached (the readings have cleared its ground by then) or the plan is dropped.
- **The gain** of a chromosome is the worth of the cells neither cleared nor planned
  within the detection range of its path, sampled every :data:`SAMPLE_STEP_M` (each cell
  counted once per chromosome), times the cell area, divided by the path's flight time.
  A cell's worth is the planning vehicle's share of it (nearer the end of its own plan
  than of a teammate's: a soft Voronoi split, :data:`SHARE_SCALE_M`), raised by
  :data:`EDGE_BONUS` where its surroundings are already searched or outside the area.

Each time a vehicle needs a point the population is seeded (last time's survivors with
their first waypoint dropped, points straight ahead, random cells still open), then
:data:`GENERATIONS` rounds of mutation (each gene moved by a Gaussian step that shrinks
round by round, or sent to a random open cell) and elitist selection keep the best
:data:`POPULATION`. The best chromosome's first waypoint is flown; the rest seeds the next
choice (receding horizon). The gains of a whole generation are computed in one compiled
call.

The pattern is exhausted once no cell is left where a target's centre could be; the
swarm core then sweeps the ground the sensor has not yet seen (the area's edges).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gcs.search.config import SearchConfig
from gcs.search.coverage import CellRaster, Coverage
from geometry.angles import wrap_pi_one
from geometry.compiled import kernel

#: Waypoints per chromosome: the leg flown and one more that judges where it leaves the
#: vehicle (a leg into a corner scores its way out).
HORIZON = 2
#: Survivors kept per vehicle, and children per generation.
POPULATION = 16
#: Rounds of mutation and selection per point chosen.
GENERATIONS = 5
#: Path samples this far apart, metres: two cells of the raster; a disk of the detection
#: range (500 m) swept in such steps clears a swath within 0.5 % of its full width.
SAMPLE_STEP_M = 100.0
#: First mutation step as a fraction of the area's larger side; it halves each round.
MUTATION_STEP_FRACTION = 0.15
#: Probability that a mutated gene is sent to a random open cell instead.
RESET_PROBABILITY = 0.15
#: Least interval between the two positions a heading is estimated from, seconds.
HEADING_SAMPLE_S = 1.0
#: The gain looks at every EVAL_STRIDE-th cell per axis (100 m for 50 m cells), each
#: standing for EVAL_STRIDE**2 cells: a quarter of the work for a swath 1000 m wide.
EVAL_STRIDE = 2
#: Scale of the shares, metres: a cell a teammate's plan ends this much nearer to is
#: worth 1 / (1 + e) = 0.27 of it to the vehicle planning, one equally near 0.5.
SHARE_SCALE_M = 300.0
#: A cell whose surroundings (within the detection range) are all searched or outside the
#: area is worth 1 + EDGE_BONUS times one in open ground. Paths that clear as much either
#: way then run along the edges and what is searched, instead of leaving slivers that
#: nothing is worth flying to until late (a target on the edge of a 3 km square found
#: at 445 s).
EDGE_BONUS = 0.3


@dataclass(frozen=True)
class Pose:
    """Where a vehicle is and where it points (north = 0, clockwise, radians)."""

    north_m: float
    east_m: float
    heading_rad: float


@dataclass(frozen=True)
class Leg:
    """One planned leg: the waypoint sent, the path's samples (metres, rows north and
    east), the poses it starts and ends in and its length (metres)."""

    waypoint: tuple[float, float]
    samples: NDArray[np.float64]
    start: Pose
    end: Pose
    length_m: float


@kernel
def _leg(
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
def _sample_path(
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
        ok, side, c_n, c_e, theta_0, arc, t_n, t_e, psi, s_n, s_e = _leg(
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


@kernel
def _count_new(
    samples: NDArray[np.float64],
    n_samples: int,
    reach_m: float,
    worth: NDArray[np.float64],
    stamp: NDArray[np.int64],
    stamp_id: int,
    north_centres_m: NDArray[np.float64],
    east_centres_m: NDArray[np.float64],
    north_lo_m: float,
    east_lo_m: float,
    cell_north_m: float,
    cell_east_m: float,
) -> float:
    # Sum of `worth` over the cells whose centre is within `reach_m` of some sample, each
    # counted once (`stamp` marks the cells this call has seen with `stamp_id`); only
    # every EVAL_STRIDE-th row and column is looked at.
    rows, cols = worth.shape
    r2 = reach_m * reach_m
    count = 0.0
    for s in range(n_samples):
        p_n, p_e = samples[s, 0], samples[s, 1]
        first_row = max(math.floor((p_n - reach_m - north_lo_m) / cell_north_m), 0)
        last_row = min(math.ceil((p_n + reach_m - north_lo_m) / cell_north_m) + 1, rows)
        first_col = max(math.floor((p_e - reach_m - east_lo_m) / cell_east_m), 0)
        last_col = min(math.ceil((p_e + reach_m - east_lo_m) / cell_east_m) + 1, cols)
        first_row += (-first_row) % EVAL_STRIDE
        first_col += (-first_col) % EVAL_STRIDE
        for i in range(first_row, last_row, EVAL_STRIDE):
            dn = north_centres_m[i] - p_n
            for j in range(first_col, last_col, EVAL_STRIDE):
                de = east_centres_m[j] - p_e
                if dn * dn + de * de <= r2 and stamp[i, j] != stamp_id:
                    stamp[i, j] = stamp_id
                    count += worth[i, j]
    return count * EVAL_STRIDE * EVAL_STRIDE


@kernel
def _population_gain(
    north_m: float,
    east_m: float,
    heading_rad: float,
    genes: NDArray[np.float64],
    radius_m: float,
    acceptance_m: float,
    step_m: float,
    reach_m: float,
    worth: NDArray[np.float64],
    stamp: NDArray[np.int64],
    first_stamp_id: int,
    north_centres_m: NDArray[np.float64],
    east_centres_m: NDArray[np.float64],
    north_lo_m: float,
    east_lo_m: float,
    cell_north_m: float,
    cell_east_m: float,
    buffer: NDArray[np.float64],
    cells_out: NDArray[np.float64],
    length_out: NDArray[np.float64],
) -> None:
    # Per chromosome (genes[p] is HORIZON x 2): worth of the new cells (in cells) and path
    # length; -1 for an infeasible one.
    for p in range(genes.shape[0]):
        n, length_m, ok, _, _, _ = _sample_path(
            north_m, east_m, heading_rad, genes[p], radius_m, acceptance_m, step_m, buffer
        )
        if not ok:
            cells_out[p] = -1
            length_out[p] = math.inf
            continue
        cells_out[p] = _count_new(
            buffer, n, reach_m, worth, stamp, first_stamp_id + p, north_centres_m,
            east_centres_m, north_lo_m, east_lo_m, cell_north_m, cell_east_m,
        )  # fmt: skip
        length_out[p] = length_m


def plan_leg(
    start: Pose,
    waypoint: tuple[float, float],
    radius_m: float,
    acceptance_m: float,
    step_m: float = SAMPLE_STEP_M,
) -> Leg | None:
    """The leg the guidance flies from `start` to `waypoint`, or None if it cannot.

    Parameters
    ----------
    start : Pose
        Where the leg starts and the heading there.
    waypoint : (north_m, east_m)
        The waypoint.
    radius_m : float
        Turning radius flown, metres.
    acceptance_m : float
        The leg ends this far short of the waypoint, where the vehicle switches to the
        next one, metres.
    step_m : float
        Spacing of the samples, metres.
    """
    size = math.ceil(2.0 * math.pi * radius_m / step_m) + 16
    size += math.ceil((math.dist((start.north_m, start.east_m), waypoint) + radius_m) / step_m)
    out = np.empty((size, 2))
    n, length_m, ok, end_n, end_e, end_heading = _sample_path(
        start.north_m, start.east_m, start.heading_rad,
        np.array([waypoint], dtype=np.float64), radius_m, acceptance_m, step_m, out,
    )  # fmt: skip
    if not ok:
        return None
    return Leg(waypoint, out[:n].copy(), start, Pose(end_n, end_e, end_heading), length_m)


class AdaptiveSearch:
    """The `adaptive` search pattern (see the module docstring).

    It sees every reading's position through :meth:`observe` (the swarm core passes
    them on), which clears ground and tracks each vehicle's heading and legs flown.

    Parameters
    ----------
    config : SearchConfig
        Radii, acceptance radius, speed and turn-rate limit, the area.
    coverage : Coverage
        The swarm's searched ground, whose cells this pattern's rasters share.
    rng : numpy.random.Generator
        The strategy's seeded generator.
    """

    def __init__(self, config: SearchConfig, coverage: Coverage, rng: np.random.Generator) -> None:
        self._config = config
        self._rng = rng
        self._radius_m = config.turn_radius_m
        self._reach_m = config.detection_range_m
        self._acceptance_m = config.acceptance_radius_m
        self._cleared: CellRaster = coverage.blank_raster()
        self._planned: CellRaster = coverage.blank_raster()
        self._layout = self._cleared.layout()
        self._uncleared = self._cleared.counts.size
        self._stamp = np.zeros(self._cleared.counts.shape, dtype=np.int64)
        self._stamp_id = 0
        north_c, east_c = self._cleared.centres_m()
        self._cell_centres = np.stack([north_c.ravel(), east_c.ravel()], axis=1)
        self._cell_area_m2 = self._layout.cell_north_m * self._layout.cell_east_m
        area = config.area
        margin_m = config.acceptance_radius_m
        self._low = np.array([area.north_m[0] - margin_m, area.east_m[0] - margin_m])
        self._high = np.array([area.north_m[1] + margin_m, area.east_m[1] + margin_m])
        self._centre = (0.5 * sum(area.north_m), 0.5 * sum(area.east_m))
        self._step_m = MUTATION_STEP_FRACTION * float(np.max(self._high - self._low))
        diagonal_m = float(np.hypot(*(self._high - self._low)))
        self._buffer = np.empty(
            (
                HORIZON
                * (
                    math.ceil(2.0 * math.pi * self._radius_m / SAMPLE_STEP_M)
                    + math.ceil((diagonal_m + 2.0 * self._radius_m) / SAMPLE_STEP_M)
                    + 4
                ),
                2,
            )
        )
        self._legs: dict[int, deque[Leg]] = {}
        self._released: set[int] = set()
        self._poses: dict[int, Pose] = {}
        self._heading_sample: dict[int, tuple[float, float, float]] = {}
        self._population: dict[int, NDArray[np.float64]] = {}

    @property
    def turn_radius_m(self) -> float:
        """The turning radius the paths are planned with, metres."""
        return self._radius_m

    # --- inputs -----------------------------------------------------------------

    def observe(self, vehicle_id: int, now_s: float, north_m: float, east_m: float) -> None:
        """A reading's position: clear the ground it rules out, track pose and legs."""
        self._uncleared -= self._cleared.add_disk(north_m, east_m, self._reach_m)
        last = self._heading_sample.get(vehicle_id)
        if last is None or now_s - last[0] >= HEADING_SAMPLE_S:
            self._heading_sample[vehicle_id] = (now_s, north_m, east_m)
            if last is not None and (north_m, east_m) != last[1:]:
                heading = math.atan2(east_m - last[2], north_m - last[1])
                self._poses[vehicle_id] = Pose(north_m, east_m, heading)
        pose = self._poses.get(vehicle_id)
        if pose is not None:
            self._poses[vehicle_id] = Pose(north_m, east_m, pose.heading_rad)
        legs = self._legs.get(vehicle_id)
        if not legs:
            return
        reached = [
            k
            for k, leg in enumerate(legs)
            if math.dist(leg.waypoint, (north_m, east_m)) <= self._acceptance_m
        ]
        if reached:
            for _ in range(reached[-1] + 1):
                self._unplan(legs.popleft())

    # --- the pattern ----------------------------------------------------------------

    def next_point(
        self, vehicle_id: int, from_north_m: float, from_east_m: float
    ) -> tuple[float, float] | None:
        """The best first waypoint of an evolved chromosome, or None when no ground is left
        that a flyable path can reach."""
        start = self._start_pose(vehicle_id, from_north_m, from_east_m)
        worth = self._worth(vehicle_id, start)
        open_index = np.flatnonzero(worth)
        if open_index.size == 0:
            return None
        genes = self._seed(vehicle_id, start, open_index)
        fitness = self._fitness(start, genes, worth)
        order = np.argsort(-fitness, kind="stable")[:POPULATION]
        genes, fitness = genes[order], fitness[order]
        for generation in range(GENERATIONS):
            children = self._mutate(genes, generation, open_index)
            genes = np.concatenate([genes, children])
            fitness = np.concatenate([fitness, self._fitness(start, children, worth)])
            order = np.argsort(-fitness, kind="stable")[:POPULATION]
            genes, fitness = genes[order], fitness[order]
        if not fitness[0] > 0.0:
            self._population.pop(vehicle_id, None)
            return None
        waypoint = (float(genes[0, 0, 0]), float(genes[0, 0, 1]))
        leg = plan_leg(start, waypoint, self._radius_m, self._acceptance_m)
        if leg is None:  # feasible as part of the chromosome, so as a leg alone
            raise RuntimeError(f"vehicle {vehicle_id}: best chromosome is not flyable")
        self._population[vehicle_id] = genes
        self._released.discard(vehicle_id)
        self._legs.setdefault(vehicle_id, deque()).append(leg)
        for north_m, east_m in leg.samples:
            self._planned.add_disk(north_m, east_m, self._reach_m)
        return waypoint

    def release(
        self,
        vehicle_id: int,
        points: Sequence[tuple[float, float]],
        last_position: tuple[float, float] | None,
    ) -> None:
        """The vehicle's plan is dropped: its legs no longer count as planned."""
        for leg in self._legs.pop(vehicle_id, deque()):
            self._unplan(leg)
        self._population.pop(vehicle_id, None)
        self._released.add(vehicle_id)

    def exhausted(self) -> bool:
        """Whether no cell is left where a target's centre could be unseen."""
        return self._uncleared == 0

    def legs(self, vehicle_id: int) -> list[Leg]:
        """The vehicle's planned legs not yet flown, in order."""
        return list(self._legs.get(vehicle_id, ()))

    def new_area_per_second(self, start: Pose, waypoints: Sequence[tuple[float, float]]) -> float:
        """Ground a path through `waypoints` from `start` newly clears per second of flight
        (neither cleared nor planned; the gain before shares and the edge bonus), m^2/s;
        -inf if a leg cannot be flown."""
        genes = np.asarray([waypoints], dtype=np.float64).reshape(1, -1, 2)
        worth = ((self._cleared.counts == 0) & (self._planned.counts == 0)).astype(np.float64)
        return float(self._fitness(start, genes, worth)[0])

    # --- internals --------------------------------------------------------------------

    def _worth(self, vehicle_id: int, start: Pose) -> NDArray[np.float64]:
        # Cells neither cleared nor planned, each worth the planning vehicle's share of it:
        # 1 / (1 + exp((d_own - d_other) / SHARE_SCALE_M)), with d_own the distance from
        # where its plan ends and d_other that from the nearest other claimant's.
        # Claimants are the vehicles with legs planned (from where their plan ends) and
        # those not yet planned for and never released (from where they are); a
        # pinpointer or a lost vehicle claims nothing.
        open_cells = (self._cleared.counts == 0) & (self._planned.counts == 0)
        others = [
            (legs[-1].end.north_m, legs[-1].end.east_m)
            for v, legs in self._legs.items()
            if v != vehicle_id and legs
        ] + [
            (pose.north_m, pose.east_m)
            for v, pose in self._poses.items()
            if v != vehicle_id and not self._legs.get(v) and v not in self._released
        ]
        if not others:
            return open_cells.astype(np.float64)
        centres = self._cell_centres
        own_m = np.hypot(centres[:, 0] - start.north_m, centres[:, 1] - start.east_m)
        points = np.asarray(others)
        other_m = np.sqrt(
            np.min(
                (centres[:, None, 0] - points[None, :, 0]) ** 2
                + (centres[:, None, 1] - points[None, :, 1]) ** 2,
                axis=1,
            )
        )
        share = 1.0 / (1.0 + np.exp(np.clip((own_m - other_m) / SHARE_SCALE_M, -50.0, 50.0)))
        return np.where(open_cells.ravel(), share, 0.0).reshape(open_cells.shape) * (
            1.0 + EDGE_BONUS * self._enclosure(open_cells)
        )

    def _enclosure(self, open_cells: NDArray[np.bool_]) -> NDArray[np.float64]:
        # Per cell, the fraction of the square of half side the detection range round it
        # that is not open (cleared, planned or outside the area), by a summed-area table.
        half = max(1, round(self._reach_m / self._layout.cell_north_m))
        closed = np.pad((~open_cells).astype(np.float64), half + 1, constant_values=1.0)
        table = closed.cumsum(axis=0).cumsum(axis=1)
        rows, cols = open_cells.shape
        side = 2 * half + 1
        i, j = np.arange(rows)[:, None] + 1, np.arange(cols)[None, :] + 1
        window = (
            table[i + side - 1, j + side - 1]
            - table[i - 1, j + side - 1]
            - table[i + side - 1, j - 1]
            + table[i - 1, j - 1]
        )
        return np.asarray(window / (side * side))

    def _unplan(self, leg: Leg) -> None:
        for north_m, east_m in leg.samples:
            self._planned.add_disk(north_m, east_m, self._reach_m, delta=-1)

    def _start_pose(self, vehicle_id: int, north_m: float, east_m: float) -> Pose:
        # The end pose of the vehicle's last planned leg if the plan ends there; its pose
        # if the plan is empty; else (a migration or pinpoint point ends the plan) the
        # point, reached on the line from where the vehicle is.
        legs = self._legs.get(vehicle_id)
        if legs and legs[-1].waypoint == (north_m, east_m):
            return legs[-1].end
        pose = self._poses.get(vehicle_id)
        if pose is not None and math.hypot(pose.north_m - north_m, pose.east_m - east_m) < 1.0:
            return pose
        if pose is None:
            from_n, from_e = 2.0 * north_m - self._centre[0], 2.0 * east_m - self._centre[1]
        else:
            from_n, from_e = pose.north_m, pose.east_m
        return Pose(north_m, east_m, math.atan2(east_m - from_e, north_m - from_n))

    def _random_cells(self, open_index: NDArray[np.intp], count: int) -> NDArray[np.float64]:
        return self._cell_centres[self._rng.choice(open_index, size=count)]

    def _seed(
        self, vehicle_id: int, start: Pose, open_index: NDArray[np.intp]
    ) -> NDArray[np.float64]:
        seeds = [self._random_cells(open_index, POPULATION * HORIZON).reshape(-1, HORIZON, 2)]
        # Straight on, at a few ranges, then anywhere open.
        ahead_m = np.array([1.0, 2.0, 3.0, 4.0, 6.0]) * self._radius_m
        straight = np.empty((ahead_m.size, HORIZON, 2))
        straight[:, 0, 0] = start.north_m + ahead_m * math.cos(start.heading_rad)
        straight[:, 0, 1] = start.east_m + ahead_m * math.sin(start.heading_rad)
        straight[:, 1:] = self._random_cells(open_index, ahead_m.size * (HORIZON - 1)).reshape(
            ahead_m.size, HORIZON - 1, 2
        )
        seeds.append(straight)
        previous = self._population.get(vehicle_id)
        legs = self._legs.get(vehicle_id)
        if previous is not None and legs and legs[-1].end == start:
            shifted = np.empty_like(previous)
            shifted[:, :-1] = previous[:, 1:]
            shifted[:, -1] = self._random_cells(open_index, previous.shape[0])
            seeds.append(shifted)
        return np.clip(np.concatenate(seeds), self._low, self._high)

    def _mutate(
        self, parents: NDArray[np.float64], generation: int, open_index: NDArray[np.intp]
    ) -> NDArray[np.float64]:
        children = parents.copy()
        shape = children.shape[:2]
        step_m = self._step_m * 0.5**generation
        moved = self._rng.random(shape) < 0.5
        # Every child differs from its parent in at least one gene.
        forced = self._rng.integers(0, shape[1], size=shape[0])
        moved[np.arange(shape[0]), forced] = True
        children[moved] += self._rng.normal(0.0, step_m, size=(int(moved.sum()), 2))
        reset = moved & (self._rng.random(shape) < RESET_PROBABILITY)
        children[reset] = self._random_cells(open_index, int(reset.sum()))
        return np.clip(children, self._low, self._high)

    def _fitness(
        self, start: Pose, genes: NDArray[np.float64], worth: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        count = genes.shape[0]
        cells = np.empty(count)
        length_m = np.empty(count)
        layout = self._layout
        _population_gain(
            start.north_m, start.east_m, start.heading_rad, np.ascontiguousarray(genes),
            self._radius_m, self._acceptance_m, SAMPLE_STEP_M, self._reach_m, worth,
            self._stamp, self._stamp_id + 1, layout.north_centres_m, layout.east_centres_m,
            layout.north_lo_m, layout.east_lo_m, layout.cell_north_m, layout.cell_east_m,
            self._buffer, cells, length_m,
        )  # fmt: skip
        self._stamp_id += count
        seconds = np.maximum(length_m, SAMPLE_STEP_M) / self._config.speed_mps
        return np.where(cells >= 0, cells * self._cell_area_m2 / seconds, -np.inf)
