"""`adaptive`: an evolutionary search whose fitness is the detection time its path saves.

Where a searching vehicle goes is chosen by a small evolutionary algorithm, one
population per vehicle. A chromosome is :data:`HORIZON` waypoints (real-coded: north and
east in metres), the vehicle's plan from where its issued legs end. Its fitness is how
much sooner the ground it searches is searched, along the path the vehicle really flies
through those waypoints:

- **The path** is what the vehicle's line-of-sight guidance flies with its turn-rate
  limit (:mod:`geometry.dubins`: a turn toward the waypoint, then the tangent) on the
  turning radius ``speed / turn-rate limit`` (601 m for the Puma) times the guidance's
  margin for the heading filter's lag (1.2: 721 m), so a planned turn is never tighter
  than the vehicle can fly. A waypoint the guidance cannot turn onto makes the
  chromosome infeasible. A teammate outside the area is planned from the point where
  the swarm core sends it in (:mod:`gcs.search.entry`).
- **Searched ground** is kept for where a target's *centre* can still be, on the cells
  of the coverage raster (:mod:`gcs.search.coverage`, 50 m for the paper's sensor): a
  cell is cleared once its centre lies within the detection range ``scan radius +
  target radius`` (500 m) of a reading, because a target centred there would have given
  that reading a positive fitness. The swath a vehicle clears is therefore
  W = 2 (scan radius + target radius), the W of the campaign's T* and of the bound.
- **Teammates' plans** count as searched, at the time they are planned to search it:
  every vehicle's issued legs not yet flown and its best chromosome after them are
  painted on a raster of the earliest planned time per cell (flown at cruise speed from
  when each leg starts). A leg is taken off once its waypoint is reached (the readings
  have cleared its ground by then), once it is :data:`OVERDUE_S` past the end first
  planned for it (its waypoint was dropped or flown otherwise) or when the plan is
  dropped (a role change, a lost vehicle).
- **The fitness** of a chromosome is the sum, over the cells its path first comes
  within the detection range of at time t before the horizon H, of
  ``min(planned time, H) - t`` (a cleared cell's planned time is 0), times the cell
  area: the ground it adds per second of flight, each square metre counted for the
  seconds by which it is searched sooner, in m^2 s. Over a uniformly placed target that
  is the expected first-detection time the path saves, which is what the campaign
  measures; the plain "new ground per second" a greedy planner maximises leaves strips
  along the edges that cost a long way back (the tail of the previous design, P90
  2.5 x the bound's). H (:meth:`AdaptiveSearch.horizon_s`) is a plan's start plus
  :data:`HORIZON_FACTOR` times the time the searching vehicles need to sweep the ground
  still open, or plus the time to fly across the area if that is longer; it is kept
  from one choice to the next until plans start near it.
- **Territories**: when the search starts the open ground is shared out among the
  searching vehicles in equal parts from where their plans start
  (:mod:`gcs.search.territory`). In a vehicle's fitness a searching teammate's territory
  that no plan reaches counts as searched when the teammate could first be there, flying
  straight from where it is; so a vehicle takes a teammate's ground only by the seconds
  it is sooner, and random genes are drawn in its own open ground. A teammate no longer
  searching (a pinpointer, a vehicle lost) claims nothing. Without this the vehicles
  abreast at the start crowded the ground where they entered and left the far ends for
  last.
- **Conflicts** cost :data:`CONFLICT_COST` per sample, more than any gain, since the
  swarm core's conflict probe (:mod:`gcs.search.conflicts`) sends both vehicles of a
  conflict on detours off their plans: a sample nearer than :data:`PLAN_SEPARATION_M` to a
  teammate's planned track at the same time (the probe projects a vehicle flying this
  pattern's points along its plan, :meth:`AdaptiveSearch.intent`), or one the probe's
  straight-line rule would call a conflict with it (for a vehicle off its plan).
- **Legs are followed**: a vehicle more than :data:`INTENT_TOLERANCE_M` off its leg's
  path (a detour, a migration point dropped at the area's edge) has its legs planned
  again from its pose, so that its planned ground, its track and its intent say where it
  really flies (without this, half the readings of a strip mission were over 250 m off
  their leg and the detours came one after another: P90 204 s instead of 134 s, pooled
  over 10 plans).

When the search starts the searching vehicles' plans are evolved together
(:data:`ROUNDS` rounds of cooperative coevolution: each vehicle's population in turn,
the others' best plans counted as searched), so no vehicle takes ground a teammate
reaches sooner; this is done :data:`ATTEMPTS` times from fresh populations and the plans
that together save the most are kept. Where the mission says where the vehicles start
(``SearchConfig.starts_ne``), this is worked out when the pattern is built, on a copy
that reads each vehicle there, and flown if the first vehicles to ask start there
(``_rehearse``): the station does not stop to plan with the fleet flying. Each time a
vehicle needs a point its population
(shifted by the waypoint issued last, a random open cell appended) is evolved again for
:data:`REPLAN_GENERATIONS` rounds against its teammates' current plans (a receding
horizon; if nothing is gained before H, once more beyond it): mutation (each gene moved
by a Gaussian step that shrinks round by round, or the chromosome's waypoint dropped and
a random open cell appended) and elitist selection keep the best :data:`POPULATION`; the
best chromosome's first waypoint is flown. The gains of a whole generation are computed
in one compiled call.

The pattern is exhausted once no cell is left where a target's centre could be; the
swarm core then sweeps the ground the sensor has not yet seen (the area's edges).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from gcs.search.config import SearchConfig
from gcs.search.conflicts import CONFLICT_M, INTENT_SAMPLES, INTENT_STEP_S
from gcs.search.conflicts import HORIZON_S as LOOK_AHEAD_S
from gcs.search.coverage import CellRaster, Coverage
from gcs.search.entry import migration_point
from gcs.search.territory import territories
from geometry.compiled import kernel
from geometry.dubins import sample_path

#: Waypoints per chromosome: enough legs to sweep a vehicle's share of the area.
HORIZON = 6
#: Survivors kept per vehicle, and children per generation.
POPULATION = 24
#: Rounds of mutation and selection per vehicle and coevolution round.
GENERATIONS = 40
#: Rounds of cooperative coevolution when the search starts.
ROUNDS = 4
#: Coevolutions from fresh populations when the search starts; the best is kept (a
#: coevolution's result varies with its random start more than it gains from more
#: rounds).
ATTEMPTS = 3
#: Rounds of mutation and selection when a vehicle needs its next point.
REPLAN_GENERATIONS = 12
#: Path samples this far apart, metres: two cells of the raster; a disk of the detection
#: range (500 m) swept in such steps clears a swath within 0.5 % of its full width.
SAMPLE_STEP_M = 100.0
#: First mutation step as a fraction of the area's larger side; it halves every
#: :data:`STEP_HALVING` generations.
MUTATION_STEP_FRACTION = 0.15
STEP_HALVING = 10
#: Probability that a gene of a child is moved (one always is).
MOVE_PROBABILITY = 0.4
#: Probability that a parent also has a child with one waypoint dropped and a random
#: open cell appended (the plan's order shifts).
DROP_PROBABILITY = 0.2
#: The horizon H as a multiple of the time the searching vehicles need to sweep the
#: ground still open (N W v): a little past the perfect sweep, where a target's P90 lies.
HORIZON_FACTOR = 1.35
#: Each sample of a path the swarm core's conflict probe would call a conflict with a
#: teammate's plan (:mod:`gcs.search.conflicts`) costs this many cell-seconds, more than
#: any gain: a conflict sends both vehicles on detours off their plans.
CONFLICT_COST = 1e9
#: A sample nearer than this to a teammate's planned track at the same time is a
#: conflict, metres: the probe, projecting both vehicles along their plans, calls one
#: under CONFLICT_M, and a vehicle flies within about 100 m of its planned path (300 m
#: instead: P90 164 s instead of 124 s, pooled over 10 plans of the strip mission).
PLAN_SEPARATION_M = 400.0
#: Teammates' planned tracks are compared every TRACK_STEP_S.
TRACK_STEP_S = 1.0
#: Where a track is when its vehicle has no plan then, metres (no vehicle is near).
FAR_M = 1e9
#: A leg not flown this long after it was planned to end is dropped, seconds.
OVERDUE_S = 60.0
#: How far a vehicle's first plan may start from where the rehearsal at the station's
#: start had it start (metres, radians of heading, seconds) for the rehearsed plans to
#: be flown: about the first second of flight.
REHEARSAL_TOLERANCE_M = 100.0
REHEARSAL_TOLERANCE_RAD = 0.1
REHEARSAL_TOLERANCE_S = 3.0
#: Least interval between the two positions a heading is estimated from, seconds.
HEADING_SAMPLE_S = 1.0
#: A vehicle farther than this from its leg's path is not flying its plan (no intent),
#: metres.
INTENT_TOLERANCE_M = 150.0


@dataclass(frozen=True)
class Pose:
    """Where a vehicle is and where it points (north = 0, clockwise, radians)."""

    north_m: float
    east_m: float
    heading_rad: float


@dataclass(frozen=True)
class Leg:
    """One planned leg: the waypoint sent, the path's samples (metres, rows north and
    east), the poses it starts and ends in, its length (metres), when it is planned to
    start and when it is dropped if its waypoint is not reached by then (seconds of
    mission time)."""

    waypoint: tuple[float, float]
    samples: NDArray[np.float64]
    start: Pose
    end: Pose
    length_m: float
    start_s: float = 0.0
    due_s: float = math.inf

    def end_s(self, speed_mps: float) -> float:
        """When the leg is planned to end, flown at `speed_mps`, seconds."""
        return self.start_s + self.length_m / speed_mps


def _nearest_sample(leg: Leg, pose: Pose) -> tuple[int, float]:
    """The index of the leg's path sample nearest to `pose` and its distance, metres."""
    off_m = np.hypot(*(leg.samples - (pose.north_m, pose.east_m)).T)
    k = int(np.argmin(off_m))
    return k, float(off_m[k])


@kernel
def visit_cells(
    samples: NDArray[np.float64],
    n_samples: int,
    start_s: float,
    speed_mps: float,
    horizon_s: float,
    reach_m: float,
    planned_s: NDArray[np.float64],
    stamp: NDArray[np.int64],
    stamp_id: int,
    north_centres_m: NDArray[np.float64],
    east_centres_m: NDArray[np.float64],
    north_lo_m: float,
    east_lo_m: float,
    cell_north_m: float,
    cell_east_m: float,
    paint: bool,
) -> float:
    """The cells a path reaches, and when (the planner's fitness and painting, and
    ``bench/plan_limit.py``'s).

    The path's samples are flown from `start_s` at `speed_mps`; each cell whose centre
    comes within `reach_m` of one before `horizon_s` is visited once (`stamp`), at the
    first such time t. With `paint`, `planned_s` takes the earlier of its time and t;
    else the sum of max(0, min(planned, horizon) - t) is returned.
    """
    rows, cols = planned_s.shape
    r2 = reach_m * reach_m
    gain = 0.0
    flown_m = 0.0
    for s in range(n_samples):
        p_n, p_e = samples[s, 0], samples[s, 1]
        if s > 0:
            flown_m += math.hypot(p_n - samples[s - 1, 0], p_e - samples[s - 1, 1])
        t = start_s + flown_m / speed_mps
        if t >= horizon_s:
            break
        first_row = max(math.floor((p_n - reach_m - north_lo_m) / cell_north_m), 0)
        last_row = min(math.ceil((p_n + reach_m - north_lo_m) / cell_north_m) + 1, rows)
        first_col = max(math.floor((p_e - reach_m - east_lo_m) / cell_east_m), 0)
        last_col = min(math.ceil((p_e + reach_m - east_lo_m) / cell_east_m) + 1, cols)
        for i in range(first_row, last_row):
            dn = north_centres_m[i] - p_n
            for j in range(first_col, last_col):
                de = east_centres_m[j] - p_e
                if dn * dn + de * de <= r2 and stamp[i, j] != stamp_id:
                    stamp[i, j] = stamp_id
                    if paint:
                        planned_s[i, j] = min(planned_s[i, j], t)
                    else:
                        gain += max(min(planned_s[i, j], horizon_s) - t, 0.0)
    return gain


@kernel
def _conflicts(
    samples: NDArray[np.float64],
    n_samples: int,
    start_s: float,
    speed_mps: float,
    tracks: NDArray[np.float64],
    tracks_start_s: float,
    tracks_step_s: float,
    separation_m: float,
    conflict_m: float,
    look_ahead_s: float,
) -> int:
    # How many of the path's samples (flown from `start_s`) are in conflict with a
    # teammate's planned track (`tracks[m, k]`: north, east and velocity at
    # tracks_start_s + k tracks_step_s): nearer than `separation_m` to it at the same
    # time (the probe projecting both along their plans calls that), or, farther apart
    # than `conflict_m`, nearer at the closest approach of both flown straight on within
    # `look_ahead_s` (the probe's rule for a vehicle off its plan).
    count = 0
    flown_m = 0.0
    for s in range(n_samples):
        p_n, p_e = samples[s, 0], samples[s, 1]
        if s > 0:
            flown_m += math.hypot(p_n - samples[s - 1, 0], p_e - samples[s - 1, 1])
        k = round((start_s + flown_m / speed_mps - tracks_start_s) / tracks_step_s)
        if k < 0 or k >= tracks.shape[1]:
            break
        step_m = 0.0
        if s + 1 < n_samples:
            step_m = math.hypot(samples[s + 1, 0] - p_n, samples[s + 1, 1] - p_e)
        for m in range(tracks.shape[0]):
            r_n, r_e = tracks[m, k, 0] - p_n, tracks[m, k, 1] - p_e
            d_m = math.hypot(r_n, r_e)
            if d_m < separation_m:
                count += 1
                continue
            if step_m == 0.0 or d_m < conflict_m:
                continue
            v_n = speed_mps * (samples[s + 1, 0] - p_n) / step_m
            v_e = speed_mps * (samples[s + 1, 1] - p_e) / step_m
            w_n, w_e = tracks[m, k, 2] - v_n, tracks[m, k, 3] - v_e
            w_sq = w_n * w_n + w_e * w_e
            t = 0.0 if w_sq == 0.0 else max(0.0, -(r_n * w_n + r_e * w_e) / w_sq)
            if 0.0 < t <= look_ahead_s and math.hypot(r_n + w_n * t, r_e + w_e * t) < conflict_m:
                count += 1
    return count


@kernel
def _population_gain(
    north_m: float,
    east_m: float,
    heading_rad: float,
    start_s: float,
    genes: NDArray[np.float64],
    radius_m: float,
    acceptance_m: float,
    step_m: float,
    speed_mps: float,
    horizon_s: float,
    reach_m: float,
    planned_s: NDArray[np.float64],
    stamp: NDArray[np.int64],
    first_stamp_id: int,
    north_centres_m: NDArray[np.float64],
    east_centres_m: NDArray[np.float64],
    north_lo_m: float,
    east_lo_m: float,
    cell_north_m: float,
    cell_east_m: float,
    buffer: NDArray[np.float64],
    gain_out: NDArray[np.float64],
    tracks: NDArray[np.float64],
    tracks_start_s: float,
    tracks_step_s: float,
    separation_m: float,
    conflict_m: float,
    look_ahead_s: float,
    conflicts_out: NDArray[np.float64],
) -> None:
    # Per chromosome (genes[p] is HORIZON x 2): its gain in cell-seconds (-inf for an
    # infeasible one) and how many of its samples are in conflict.
    for p in range(genes.shape[0]):
        n, _, ok, _, _, _ = sample_path(
            north_m, east_m, heading_rad, genes[p], radius_m, acceptance_m, step_m, buffer
        )
        if not ok:
            gain_out[p] = -math.inf
            conflicts_out[p] = 0.0
            continue
        gain_out[p] = visit_cells(
            buffer, n, start_s, speed_mps, horizon_s, reach_m, planned_s, stamp,
            first_stamp_id + p, north_centres_m, east_centres_m, north_lo_m, east_lo_m,
            cell_north_m, cell_east_m, False,
        )  # fmt: skip
        conflicts_out[p] = _conflicts(
            buffer, n, start_s, speed_mps, tracks, tracks_start_s, tracks_step_s, separation_m,
            conflict_m, look_ahead_s,
        )  # fmt: skip


def plan_leg(
    start: Pose,
    waypoint: tuple[float, float],
    radius_m: float,
    acceptance_m: float,
    step_m: float = SAMPLE_STEP_M,
    start_s: float = 0.0,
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
    start_s : float
        When the leg starts, seconds of mission time.
    """
    size = math.ceil(2.0 * math.pi * radius_m / step_m) + 16
    size += math.ceil((math.dist((start.north_m, start.east_m), waypoint) + radius_m) / step_m)
    out = np.empty((size, 2))
    n, length_m, ok, end_n, end_e, end_heading = sample_path(
        start.north_m, start.east_m, start.heading_rad,
        np.array([waypoint], dtype=np.float64), radius_m, acceptance_m, step_m, out,
    )  # fmt: skip
    if not ok:
        return None
    return Leg(waypoint, out[:n].copy(), start, Pose(end_n, end_e, end_heading), length_m, start_s)


class AdaptiveSearch:
    """The `adaptive` search pattern (see the module docstring).

    It sees every reading's position through :meth:`observe` (the swarm core passes
    them on), which clears ground and tracks each vehicle's pose, the mission time and
    the legs flown.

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
        self._speed_mps = config.speed_mps
        self._cleared: CellRaster = coverage.blank_raster()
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
        self._crossing_s = diagonal_m / self._speed_mps
        self._track_steps = math.ceil(
            HORIZON * (diagonal_m + 2.0 * math.pi * self._radius_m) / self._speed_mps / TRACK_STEP_S
        )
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
        self._now_s = 0.0
        self._horizon: float | None = None
        self._legs: dict[int, deque[Leg]] = {}
        self._released: set[int] = set()
        self._poses: dict[int, Pose] = {}
        self._heading_sample: dict[int, tuple[float, float, float]] = {}
        self._followed_s: dict[int, float] = {}
        # Candidate plans from where each vehicle's issued legs end (the pose they start
        # from), best first, and the best one's fitness.
        self._population: dict[int, NDArray[np.float64]] = {}
        self._plan_start: dict[int, Pose] = {}
        self._best: dict[int, float] = {}
        self._compile_kernels()
        # The start's plans, worked out while the station is built (see _rehearse): per
        # vehicle its population, the pose and time its plan starts from, its best gain;
        # and the horizon they were judged against.
        self._rehearsed: dict[int, tuple[NDArray[np.float64], Pose, float, float]] = {}
        self._rehearsed_horizon_s: float | None = None
        # Per cell the id of the vehicle whose territory it is (see _share): from the
        # mission's starts if it says where they are, else once the search starts.
        self._owner: NDArray[np.int64] | None = None
        if config.starts_ne:
            self._rehearse(coverage)

    @property
    def turn_radius_m(self) -> float:
        """The turning radius the paths are planned with, metres."""
        return self._radius_m

    # --- inputs -----------------------------------------------------------------

    def observe(self, vehicle_id: int, now_s: float, north_m: float, east_m: float) -> None:
        """A reading's position: clear the ground it rules out, track pose and legs."""
        self._now_s = max(self._now_s, now_s)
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
        if pose is not None and now_s - self._followed_s.get(vehicle_id, -math.inf) >= (
            HEADING_SAMPLE_S
        ):
            self._followed_s[vehicle_id] = now_s
            self._follow(vehicle_id, self._poses[vehicle_id], now_s)
            legs = self._legs[vehicle_id]
        # A leg long overdue was not flown (its waypoint dropped as out of reach, the plan
        # flown otherwise): its ground is no longer anyone's.
        while legs and now_s > legs[0].due_s:
            legs.popleft()
        reached = [
            k
            for k, leg in enumerate(legs)
            if math.dist(leg.waypoint, (north_m, east_m)) <= self._acceptance_m
        ]
        if reached:
            for _ in range(reached[-1] + 1):
                legs.popleft()

    def _follow(self, vehicle_id: int, pose: Pose, now_s: float) -> None:
        # A vehicle more than INTENT_TOLERANCE_M off its leg's path (a detour, a migration
        # point dropped on entering the area, the guidance's own turn) flies its legs from
        # where it is: they are planned again from its pose, and its plan after them.
        legs = self._legs[vehicle_id]
        if _nearest_sample(legs[0], pose)[1] <= INTENT_TOLERANCE_M:
            return
        start, start_s = pose, now_s
        followed: deque[Leg] = deque()
        for old in legs:
            leg = plan_leg(start, old.waypoint, self._radius_m, self._acceptance_m, start_s=start_s)
            if leg is None:  # inside the turning circle from here: the rest as planned
                followed.extend(list(legs)[len(followed) :])
                break
            # Planned again, still due when first planned: a leg no one flies (its waypoint
            # dropped) is not kept alive by following.
            followed.append(replace(leg, due_s=old.due_s))
            start, start_s = leg.end, leg.end_s(self._speed_mps)
        self._legs[vehicle_id] = followed
        if vehicle_id in self._plan_start:
            self._plan_start[vehicle_id] = followed[-1].end

    # --- the pattern ----------------------------------------------------------------

    def next_point(
        self, vehicle_id: int, from_north_m: float, from_east_m: float
    ) -> tuple[float, float] | None:
        """The first waypoint of the vehicle's best evolved plan, or None when no ground is
        left that a flyable path can reach."""
        open_index = self._open_index()
        if open_index.size == 0:
            return None
        start = self._start_pose(vehicle_id, from_north_m, from_east_m)
        if vehicle_id not in self._population:
            group = [vehicle_id] + [
                v
                for v in sorted(self._heading_sample)
                if v != vehicle_id
                and v not in self._population
                and v not in self._released
                and not self._legs.get(v)
            ]
            first = {v: self._entry_pose(v) for v in group[1:]}
            first[vehicle_id] = start
            if not self._adopt_rehearsal(first):
                self._share(first)
                self._coevolve(first)
        else:
            self._evolve(vehicle_id, start, REPLAN_GENERATIONS)
        if not self._best[vehicle_id] > 0.0:
            # Nothing open within reach before the horizon: look beyond it.
            self._horizon = None
            self._evolve(vehicle_id, start, REPLAN_GENERATIONS)
        genes, fitness = self._population[vehicle_id], self._best[vehicle_id]
        if not fitness > 0.0:
            self._population.pop(vehicle_id, None)
            return None
        waypoint = (float(genes[0, 0, 0]), float(genes[0, 0, 1]))
        leg = plan_leg(
            start,
            waypoint,
            self._radius_m,
            self._acceptance_m,
            start_s=self._start_s(vehicle_id, start),
        )
        if leg is None:  # feasible as part of the chromosome, so as a leg alone
            raise RuntimeError(f"vehicle {vehicle_id}: best chromosome is not flyable")
        leg = replace(leg, due_s=leg.end_s(self._speed_mps) + OVERDUE_S)
        shifted = np.empty_like(genes)
        shifted[:, :-1] = genes[:, 1:]
        shifted[:, -1] = self._random_cells(open_index, genes.shape[0])
        self._population[vehicle_id] = shifted
        self._plan_start[vehicle_id] = leg.end
        self._released.discard(vehicle_id)
        self._legs.setdefault(vehicle_id, deque()).append(leg)
        return waypoint

    def release(
        self,
        vehicle_id: int,
        points: Sequence[tuple[float, float]],
        last_position: tuple[float, float] | None,
    ) -> None:
        """The vehicle's plan is dropped: its legs and plan no longer count as planned."""
        self._legs.pop(vehicle_id, None)
        self._population.pop(vehicle_id, None)
        self._released.add(vehicle_id)

    def exhausted(self) -> bool:
        """Whether no cell is left where a target's centre could be unseen."""
        return self._uncleared == 0

    def legs(self, vehicle_id: int) -> list[Leg]:
        """The vehicle's issued legs not yet flown, in order."""
        return list(self._legs.get(vehicle_id, ()))

    def intent(self, vehicle_id: int) -> NDArray[np.float64] | None:
        """Where the vehicle's issued legs and plan put it every INTENT_STEP_S over the
        conflict probe's horizon, from where it was last seen and flown on at cruise speed
        (rows north, east; INTENT_SAMPLES of them); None if it is more than
        INTENT_TOLERANCE_M off its leg's path or its plan ends sooner."""
        legs = self._legs.get(vehicle_id)
        pose = self._poses.get(vehicle_id)
        if not legs or pose is None:
            return None
        k, off_m = _nearest_sample(legs[0], pose)
        if off_m > INTENT_TOLERANCE_M:
            return None
        here = np.array([[pose.north_m, pose.east_m]])
        pieces = [here, legs[0].samples[k + 1 :], *(leg.samples for leg in list(legs)[1:])]
        path = self._plan_path(vehicle_id)
        if path is not None:
            pieces.append(path[0])
        points = np.concatenate(pieces)
        along_m = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
        wanted_m = self._speed_mps * INTENT_STEP_S * np.arange(INTENT_SAMPLES)
        if wanted_m[-1] > along_m[-1]:
            return None
        north_m = np.interp(wanted_m, along_m, points[:, 0])
        return np.stack([north_m, np.interp(wanted_m, along_m, points[:, 1])], axis=1)

    def plan(self, vehicle_id: int) -> NDArray[np.float64] | None:
        """The vehicle's best plan after its issued legs (HORIZON x 2, metres), if any."""
        population = self._population.get(vehicle_id)
        return None if population is None else population[0].copy()

    def new_area_per_second(self, start: Pose, waypoints: Sequence[tuple[float, float]]) -> float:
        """Ground a path through `waypoints` from `start` newly clears per second of flight
        (neither cleared nor planned by any vehicle), m^2/s; -inf if a leg cannot be flown."""
        n, length_m, ok, _, _, _ = sample_path(
            start.north_m, start.east_m, start.heading_rad,
            np.asarray(waypoints, dtype=np.float64).reshape(-1, 2), self._radius_m,
            self._acceptance_m, SAMPLE_STEP_M, self._buffer,
        )  # fmt: skip
        if not ok:
            return -math.inf
        reached_s = np.full(self._cleared.counts.shape, math.inf)
        self._paint(self._buffer[:n], 0.0, reached_s)
        cells = np.count_nonzero(np.isfinite(reached_s) & np.isinf(self._planned_s(exclude=None)))
        seconds = max(length_m, SAMPLE_STEP_M) / self._speed_mps
        return float(cells * self._cell_area_m2 / seconds)

    def seconds_saved(
        self, vehicle_id: int, start: Pose, start_s: float, waypoints: Sequence[tuple[float, float]]
    ) -> float:
        """The gain of a plan for `vehicle_id` through `waypoints` from `start` at
        `start_s`: the square-metre seconds by which it searches ground sooner than
        teammates' plans and the vehicle's own issued legs do, within the horizon; -inf
        if a leg cannot be flown."""
        return float(self._judge(vehicle_id, start, start_s, waypoints)[0])

    def conflicts(
        self, vehicle_id: int, start: Pose, start_s: float, waypoints: Sequence[tuple[float, float]]
    ) -> int:
        """How many of the path's samples the swarm core's conflict probe would call a
        conflict with a teammate's plan (each costs CONFLICT_COST in the fitness)."""
        return int(self._judge(vehicle_id, start, start_s, waypoints)[1])

    def _judge(
        self, vehicle_id: int, start: Pose, start_s: float, waypoints: Sequence[tuple[float, float]]
    ) -> tuple[float, float]:
        # The gain and the conflicts of one plan for `vehicle_id`.
        genes = np.asarray([waypoints], dtype=np.float64).reshape(1, -1, 2)
        planned_s = self._others_s(vehicle_id)
        tracks = self._tracks(exclude=vehicle_id)
        gain, conflicts = self._fitness(start, start_s, genes, planned_s, tracks)
        return float(gain[0]), float(conflicts[0])

    def horizon_s(self, start_s: float | None = None) -> float:
        """The horizon H, seconds of mission time.

        It is set to a plan's start (`start_s`, or now) plus HORIZON_FACTOR times the
        time the searching vehicles need to sweep the open ground at N W v, or plus the
        time to fly across the area if that is longer (so that the farthest open ground
        is worth flying to), and kept, so that a plan is judged alike from one waypoint
        to the next, until a plan starts within half that crossing time of it.
        """
        base_s = self._now_s if start_s is None else max(self._now_s, start_s)
        if self._horizon is None or base_s >= self._horizon - 0.5 * self._crossing_s:
            searching = max(1, len({*self._heading_sample} - self._released))
            rate_m2ps = searching * 2.0 * self._reach_m * self._speed_mps
            sweep_s = HORIZON_FACTOR * self._uncleared * self._cell_area_m2 / rate_m2ps
            self._horizon = base_s + max(sweep_s, self._crossing_s)
        return self._horizon

    # --- internals --------------------------------------------------------------------

    def _coevolve(self, starts: dict[int, Pose]) -> None:
        # The group's plans from `starts`, evolved together (ROUNDS rounds, each vehicle
        # in turn against the others' best), ATTEMPTS times from fresh populations; the
        # attempt whose plans together save the most seconds is kept.
        kept: dict[int, tuple[NDArray[np.float64], Pose, float]] = {}
        kept_score = -math.inf
        for _ in range(ATTEMPTS if len(starts) > 1 else 1):
            for v in starts:
                self._population.pop(v, None)
            for _ in range(ROUNDS if len(starts) > 1 else 1):
                for v, start in starts.items():
                    self._evolve(v, start, GENERATIONS)
            planned_s = self._planned_s(exclude=None)
            score = float(np.sum(np.maximum(self.horizon_s() - planned_s, 0.0)))
            if score > kept_score:
                kept_score = score
                kept = {
                    v: (self._population[v], self._plan_start[v], self._best[v]) for v in starts
                }
        for v, (population, start, best) in kept.items():
            self._population[v], self._plan_start[v], self._best[v] = population, start, best

    def _evolve(self, vehicle_id: int, start: Pose, generations: int) -> None:
        # The vehicle's population, seeded from its last one (or at random) and evolved
        # against the others' plans; leaves it sorted, with its start and the best one's
        # gain.
        planned_s = self._others_s(vehicle_id)
        # Random genes go to cells no one else plans for or claims (the vehicle's own
        # territory, a teammate's no longer searched), or any open cell if none is left.
        open_index = np.flatnonzero(np.isinf(planned_s))
        if open_index.size == 0:
            open_index = self._open_index()
        tracks = self._tracks(exclude=vehicle_id)
        start_s = self._start_s(vehicle_id, start)
        genes = self._seed(vehicle_id, start, open_index)
        gain, conflicts = self._fitness(start, start_s, genes, planned_s, tracks)
        for generation in range(generations + 1):
            # Selection ranks the gain less the conflicts' cost.
            order = np.argsort(-(gain - CONFLICT_COST * conflicts), kind="stable")[:POPULATION]
            genes, gain, conflicts = genes[order], gain[order], conflicts[order]
            if generation == generations:
                break
            children = self._mutate(genes, generation, open_index)
            child_gain, child_conflicts = self._fitness(start, start_s, children, planned_s, tracks)
            genes = np.concatenate([genes, children])
            gain = np.concatenate([gain, child_gain])
            conflicts = np.concatenate([conflicts, child_conflicts])
        self._population[vehicle_id] = genes
        self._plan_start[vehicle_id] = start
        self._best[vehicle_id] = float(gain[0])

    def _share(self, starts: dict[int, Pose]) -> None:
        # The open ground shared out among the group starting the search, from where
        # their plans start (a group of one: no territories, it searches alone).
        self._owner = None
        if len(starts) < 2:
            return
        ids = sorted(starts)
        points = np.array([[starts[v].north_m, starts[v].east_m] for v in ids])
        self._owner = np.asarray(ids)[territories(self._cell_centres, points)]

    def _others_s(self, vehicle_id: int) -> NDArray[np.float64]:
        # What a plan of `vehicle_id` is judged against, per cell: the earliest time its
        # teammates' plans or its own issued legs search it (_planned_s), or else, in a
        # searching teammate's territory, when that teammate could first be there, flying
        # straight from where it is: taking it gains only the seconds by which it is sooner.
        planned_s = self._planned_s(exclude=vehicle_id)
        if self._owner is None:
            return planned_s
        flat = planned_s.reshape(-1)
        for v in sorted({*self._heading_sample} - self._released - {vehicle_id}):
            cells = np.flatnonzero((self._owner == v) & np.isinf(flat))
            pose = self._poses.get(v)
            here = self._heading_sample[v][1:] if pose is None else (pose.north_m, pose.east_m)
            away_m = self._cell_centres[cells] - np.asarray(here)
            flat[cells] = self._now_s + np.hypot(away_m[:, 0], away_m[:, 1]) / self._speed_mps
        return planned_s

    def _start_s(self, vehicle_id: int, start: Pose) -> float:
        # When a plan from `start` begins: as the vehicle's issued legs end, or (none left
        # to fly) once it has flown straight from where it was last seen to `start`.
        legs = self._legs.get(vehicle_id)
        if legs:
            return max(self._now_s, legs[-1].end_s(self._speed_mps))
        seen = self._heading_sample.get(vehicle_id)
        if seen is None:
            return self._now_s
        return self._now_s + math.dist(seen[1:], (start.north_m, start.east_m)) / self._speed_mps

    def _entry_pose(self, vehicle_id: int) -> Pose:
        # Where a teammate not yet planned for will start its plan: where the swarm core
        # sends it into the area if it is outside, else where it is.
        position = self._heading_sample[vehicle_id][1:]
        config = self._config
        if not config.area.contains(*position):
            position = migration_point(
                config.area, config.vehicle_ids, self._acceptance_m, vehicle_id, position
            )
        return self._start_pose(vehicle_id, *position)

    def _plan_path(self, vehicle_id: int) -> tuple[NDArray[np.float64], float] | None:
        # The samples of the vehicle's best plan after its issued legs and when it starts,
        # None without a (flyable) plan.
        population = self._population.get(vehicle_id)
        if population is None:
            return None
        start = self._plan_start[vehicle_id]
        n, _, ok, _, _, _ = sample_path(
            start.north_m, start.east_m, start.heading_rad, population[0], self._radius_m,
            self._acceptance_m, SAMPLE_STEP_M, self._buffer,
        )  # fmt: skip
        return (self._buffer[:n].copy(), self._start_s(vehicle_id, start)) if ok else None

    def _planned_s(self, exclude: int | None) -> NDArray[np.float64]:
        # Per cell, the earliest time a plan searches it: 0 where cleared, inf where no
        # plan reaches. Every vehicle's issued legs count, and every plan but the excluded
        # vehicle's.
        planned_s = np.where(self._cleared.counts > 0, 0.0, math.inf)
        for legs in self._legs.values():
            for leg in legs:
                self._paint(leg.samples, leg.start_s, planned_s)
        for vehicle_id in sorted(self._population.keys() - {exclude}):
            path = self._plan_path(vehicle_id)
            if path is not None:
                self._paint(*path, planned_s)
        return planned_s

    def _tracks(self, exclude: int) -> NDArray[np.float64]:
        # Where every other vehicle's issued legs and plan put it (north, east, velocity
        # north, east) every TRACK_STEP_S from now; rows are vehicles, far away before
        # and after its plan.
        grid_s = self._now_s + TRACK_STEP_S * np.arange(self._track_steps)
        tracks = []
        for vehicle_id in sorted({*self._legs, *self._population} - {exclude}):
            pieces = [(leg.samples, leg.start_s) for leg in self._legs.get(vehicle_id, ())]
            path = self._plan_path(vehicle_id)
            if path is not None:
                pieces.append(path)
            times, points = [], []
            for samples, start_s in pieces:
                if samples.shape[0] < 2:
                    continue
                chords_m = np.hypot(*np.diff(samples, axis=0).T)
                times.append(
                    start_s + np.concatenate([[0.0], np.cumsum(chords_m)]) / self._speed_mps
                )
                points.append(samples)
            if not times:
                continue
            t_s, xy = np.concatenate(times), np.concatenate(points)
            order = np.argsort(t_s, kind="stable")
            t_s, xy = t_s[order], xy[order]
            track = np.empty((grid_s.size, 4))
            track[:, 0] = np.interp(grid_s, t_s, xy[:, 0])
            track[:, 1] = np.interp(grid_s, t_s, xy[:, 1])
            track[:, 2:] = np.gradient(track[:, :2], TRACK_STEP_S, axis=0)
            track[(grid_s < t_s[0]) | (grid_s > t_s[-1])] = (FAR_M, FAR_M, 0.0, 0.0)
            tracks.append(track)
        if not tracks:
            return np.full((1, 1, 4), FAR_M)
        return np.stack(tracks)

    def _paint(
        self, samples: NDArray[np.float64], start_s: float, planned_s: NDArray[np.float64]
    ) -> None:
        layout = self._layout
        self._stamp_id += 1
        visit_cells(
            samples, samples.shape[0], start_s, self._speed_mps, math.inf, self._reach_m, planned_s,
            self._stamp, self._stamp_id, layout.north_centres_m, layout.east_centres_m,
            layout.north_lo_m, layout.east_lo_m, layout.cell_north_m, layout.cell_east_m, True,
        )  # fmt: skip

    def _open_index(self) -> NDArray[np.intp]:
        # The cells not cleared.
        return np.flatnonzero(self._cleared.counts == 0)

    def _start_pose(self, vehicle_id: int, north_m: float, east_m: float) -> Pose:
        # The end pose of the vehicle's last issued leg if the plan ends there; its pose
        # if the plan is empty; else (a migration or pinpoint point ends the plan) the
        # point, reached on the line from where the vehicle is.
        legs = self._legs.get(vehicle_id)
        if legs and legs[-1].waypoint == (north_m, east_m):
            return legs[-1].end
        pose = self._poses.get(vehicle_id)
        if pose is not None and math.hypot(pose.north_m - north_m, pose.east_m - east_m) < 1.0:
            return pose
        seen = self._heading_sample.get(vehicle_id)
        if pose is not None:
            from_n, from_e = pose.north_m, pose.east_m
        elif seen is not None and math.dist(seen[1:], (north_m, east_m)) >= 1.0:
            from_n, from_e = seen[1:]
        else:  # where nothing says otherwise, vehicles start heading for the area's centre
            from_n, from_e = 2.0 * north_m - self._centre[0], 2.0 * east_m - self._centre[1]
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
        if previous is not None:
            seeds.append(previous)
        return np.clip(np.concatenate(seeds), self._low, self._high)

    def _mutate(
        self, parents: NDArray[np.float64], generation: int, open_index: NDArray[np.intp]
    ) -> NDArray[np.float64]:
        children = parents.copy()
        count, genes = children.shape[:2]
        step_m = self._step_m * 0.5 ** (generation / STEP_HALVING)
        moved = self._rng.random((count, genes)) < MOVE_PROBABILITY
        # Every child differs from its parent in at least one gene.
        moved[np.arange(count), self._rng.integers(0, genes, size=count)] = True
        children[moved] += self._rng.normal(0.0, step_m, size=(int(moved.sum()), 2))
        dropping = np.flatnonzero(self._rng.random(count) < DROP_PROBABILITY)
        dropped = parents[dropping].copy()
        for row, k in enumerate(self._rng.integers(0, genes, size=dropping.size)):
            dropped[row, k:-1] = dropped[row, k + 1 :].copy()
        dropped[:, -1] = self._random_cells(open_index, dropping.size)
        return np.clip(np.concatenate([children, dropped]), self._low, self._high)

    def _rehearse(self, coverage: Coverage) -> None:
        # The start's coevolution, run now on a copy of this pattern that has read every
        # vehicle at its start at t = 0 (where the mission puts it), so that the station
        # does not stop to plan (6 s for four vehicles, 30 s for sixteen) with the fleet
        # flying: over UDP the fleet flew that long without a plan and, on a loaded
        # machine, went into its link-loss failsafe. A copy, because a fleet elsewhere
        # than the mission says must not have ground cleared where it is not.
        rehearsal = AdaptiveSearch(replace(self._config, starts_ne=()), coverage, self._rng)
        for vehicle_id, north_m, east_m in self._config.starts_ne:
            rehearsal.observe(vehicle_id, 0.0, north_m, east_m)
        # In the order of a first plan asked for by the lowest id (the swarm core asks in
        # id order): its teammates' populations first, then its own.
        ids = sorted(rehearsal._heading_sample)
        starts = {v: rehearsal._entry_pose(v) for v in [*ids[1:], *ids[:1]]}
        rehearsal._share(starts)
        rehearsal._coevolve(starts)
        self._rehearsed = {
            v: (
                rehearsal._population[v],
                rehearsal._plan_start[v],
                rehearsal._start_s(v, start),
                rehearsal._best[v],
            )
            for v, start in starts.items()
        }
        self._rehearsed_horizon_s = rehearsal._horizon
        self._owner = rehearsal._owner

    def _adopt_rehearsal(self, starts: dict[int, Pose]) -> bool:
        # The rehearsed plans for a first group whose vehicles are all those rehearsed and
        # start within REHEARSAL_TOLERANCE_M, REHEARSAL_TOLERANCE_RAD and
        # REHEARSAL_TOLERANCE_S of where and when the rehearsal had them start. Only ever
        # the first group: after it the ground and the plans have moved on.
        rehearsed, self._rehearsed = self._rehearsed, {}
        if set(starts) != set(rehearsed):
            return False
        for v, start in starts.items():
            _, pose, start_s, _ = rehearsed[v]
            turn_rad = abs(math.remainder(start.heading_rad - pose.heading_rad, math.tau))
            if (
                math.hypot(start.north_m - pose.north_m, start.east_m - pose.east_m)
                > REHEARSAL_TOLERANCE_M
                or turn_rad > REHEARSAL_TOLERANCE_RAD
                or abs(self._start_s(v, start) - start_s) > REHEARSAL_TOLERANCE_S
            ):
                return False
        for v, (population, pose, _, best) in rehearsed.items():
            self._population[v], self._plan_start[v], self._best[v] = population, pose, best
        self._horizon = self._rehearsed_horizon_s
        return True

    def _compile_kernels(self) -> None:
        # The kernels called once on throwaway rasters of this pattern's shape, so that a
        # machine's first run compiles them (3 s) while the station is built, before any
        # vehicle is heard, not at the first plan with the fleet flying. With the
        # compiled code cached on disk this only loads it (0.3 s) a little earlier.
        planned_s = np.full(self._cleared.counts.shape, math.inf)
        centre = Pose(*self._centre, 0.0)
        genes = np.tile(self._centre, (1, HORIZON, 1))
        self._fitness(centre, 0.0, genes, planned_s, np.full((1, 1, 4), FAR_M), horizon_s=0.0)
        self._paint(genes[0], 0.0, planned_s)

    def _fitness(
        self,
        start: Pose,
        start_s: float,
        genes: NDArray[np.float64],
        planned_s: NDArray[np.float64],
        tracks: NDArray[np.float64],
        horizon_s: float | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        # Per chromosome: the gain (m^2 s; -inf if infeasible) and the number of samples
        # in conflict with a teammate's plan; against the horizon H from `start_s` unless
        # `horizon_s` is given (the compile call, which must not set H).
        if horizon_s is None:
            horizon_s = self.horizon_s(start_s)
        count = genes.shape[0]
        gain = np.empty(count)
        conflicts = np.empty(count)
        layout = self._layout
        _population_gain(
            start.north_m, start.east_m, start.heading_rad, start_s,
            np.ascontiguousarray(genes), self._radius_m, self._acceptance_m, SAMPLE_STEP_M,
            self._speed_mps, horizon_s, self._reach_m, planned_s, self._stamp,
            self._stamp_id + 1, layout.north_centres_m, layout.east_centres_m,
            layout.north_lo_m, layout.east_lo_m, layout.cell_north_m, layout.cell_east_m,
            self._buffer, gain, tracks, self._now_s, TRACK_STEP_S, PLAN_SEPARATION_M,
            CONFLICT_M, LOOK_AHEAD_S,
            conflicts,
        )  # fmt: skip
        self._stamp_id += count
        return gain * self._cell_area_m2, conflicts
