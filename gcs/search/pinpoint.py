"""Pinpointing a detected target: the paper's adaptive algorithm, then passes across the estimate.

The paper's adaptive-evolutionary algorithm keeps a "best guess so far": the nearest
chromosome of the position with the highest fitness read on the target, and mutates it
less as that fitness rises, so successive points close in on the target
(:func:`adaptive_mutation`).
The grid cannot place a target better than its spacing, so each target also carries a
least-squares estimate of its centre (:mod:`gcs.search.estimator`); once that estimate
is finer than the grid, pinpointers fly straight passes across it instead, in turning
directions, which brings in readings near fitness 1 from several sides.

A track starts unconfirmed: the sensor may err, and a false alarm is one positive
reading the readings around it contradict. It is confirmed once one robust fit explains
``config.confirmation.positive_readings`` of its positive readings
(:func:`~gcs.search.estimator.robust_fit_centre`); the swarm converges only then
(:mod:`gcs.search.strategy`). A reading moves the best guess only if the vehicle's
previous reading supports it (no jump in fitness larger than the distance between them
allows, plus the outlier threshold), so a false alarm cannot become the best guess of a
target in view.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gcs.search.chromosome import MAX_MUTATION_RATE, ChromosomeGrid, from_gray, to_gray
from gcs.search.config import SearchConfig
from gcs.search.estimator import (
    CentreFit,
    RadiusCheck,
    abeam_points,
    check_radius,
    distance_for_fitness_m,
    max_bearing_gap_rad,
    principal_mirror,
    robust_fit_centre,
)
from gcs.search.records import BestGuessUpdate, EstimateUpdate, TargetEstimate

# Successive pass directions step by the golden fraction of a half turn: any run of
# consecutive passes spreads its directions nearly evenly over [0, pi).
_PASS_STEP_RAD = math.pi * (math.sqrt(5.0) - 1.0) / 2.0

# Readings taken 8 m apart carry much the same information: a fit uses at most this many,
# evenly spread over the target's record, which bounds its cost during long pinpointing.
_MAX_FIT_READINGS = 400

# Allowance for sensor noise and for readings stamped with the vehicle's position a
# little off where the sensor looked, metres.
_REACH_MARGIN_M = 100.0


def adaptive_mutation(
    best: BestGuess,
    grid: ChromosomeGrid,
    scan_radius_m: float,
    target_radius_m: float,
    rng: np.random.Generator,
) -> int:
    """The adaptive algorithm's child of the best guess: mutation falls as fitness rises.

    The best reading's fitness f says how far the target's centre is from where it was
    read: d(f) (:func:`~gcs.search.estimator.distance_for_fitness_m`), 500 m at f = 0 for
    the paper's radii, 0 at f = 1. Each axis index of the best guess's code is mutated in
    its Gray code (neighbouring cells differ in one bit, so no move of one cell needs many
    flips): a bit may flip, at the maximum rate 0.5, only if flipping it alone moves the
    index by no more than the cells d(f) spans, and a child moved farther along an axis
    is drawn again. As fitness rises fewer bits may flip and the children close in on the
    best guess, which is the paper's principle with a mutation that keeps it.

    The floor: the flips to the neighbouring cells are always allowed, and a child equal
    to its parent is drawn again, so every point sent is a new look (at f = 1 the plain
    ``0.5 (1 - f)`` law re-sent the same point for ever).

    Returns
    -------
    int
        The child's code.
    """
    distance_m = distance_for_fitness_m(best.fitness, scan_radius_m, target_radius_m)
    i_north, i_east = divmod(best.code, grid.cells_per_axis)
    reach_north = max(1, math.ceil(distance_m / grid.spacing_north_m))
    reach_east = max(1, math.ceil(distance_m / grid.spacing_east_m))
    while True:
        north = _mutate_axis(i_north, reach_north, grid.bits_per_axis, rng)
        east = _mutate_axis(i_east, reach_east, grid.bits_per_axis, rng)
        if (north, east) != (i_north, i_east):
            return north * grid.cells_per_axis + east


def _mutate_axis(index: int, reach_cells: int, n_bits: int, rng: np.random.Generator) -> int:
    # Terminates: flipping no bit gives the parent, which is within reach.
    gray = to_gray(index)
    allowed = [
        bit for bit in range(n_bits) if abs(from_gray(gray ^ (1 << bit)) - index) <= reach_cells
    ]
    while True:
        flips = rng.random(len(allowed)) < MAX_MUTATION_RATE
        mask = sum(1 << bit for bit, flip in zip(allowed, flips, strict=True) if flip)
        child = from_gray(gray ^ mask)
        if abs(child - index) <= reach_cells:
            return child


@dataclass(frozen=True)
class BestGuess:
    """The adaptive algorithm's best guess so far.

    Parameters
    ----------
    code : int
        Nearest chromosome of the position of the best reading.
    fitness : float
        Fitness of that reading.
    north_m, east_m : float
        Where it was taken, metres.
    """

    code: int
    fitness: float
    north_m: float
    east_m: float


def improve_best_guess(
    best: BestGuess, grid: ChromosomeGrid, north_m: float, east_m: float, fitness: float
) -> BestGuess:
    """The best guess after a reading: replaced only by a strictly higher fitness."""
    if fitness <= best.fitness:
        return best
    return BestGuess(grid.encode(north_m, east_m), fitness, north_m, east_m)


def crossing_pass(
    centre: tuple[float, float],
    direction_rad: float,
    start: tuple[float, float],
    approach_m: float,
    exit_m: float,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Two waypoints whose straight leg crosses a centre along a direction.

    The pass runs from ``centre - approach_m * u`` to ``centre + exit_m * u``, with ``u``
    the direction's unit vector flipped if needed so the pass begins at the end nearer
    `start`. A vehicle released anywhere within the acceptance radius ``a`` of the first
    point flies a leg that misses the centre by at most
    ``a * exit_m / (approach_m + exit_m)``.

    Returns
    -------
    (entry, exit) : tuple of (north_m, east_m)
    """
    u = np.array([math.cos(direction_rad), math.sin(direction_rad)])
    c = np.asarray(centre, dtype=np.float64)
    s = np.asarray(start, dtype=np.float64)
    if np.linalg.norm(s - (c + approach_m * u)) < np.linalg.norm(s - (c - approach_m * u)):
        u = -u
    entry, leave = c - approach_m * u, c + exit_m * u
    return (float(entry[0]), float(entry[1])), (float(leave[0]), float(leave[1]))


class TargetTrack:
    """Everything known of one target: its readings, best guess and centre estimate.

    Positive readings attributed to the target and zero readings taken near it are kept
    until it is pinpointed; from then on its estimate is frozen (the reported value) and
    new readings only count. It is unconfirmed until a robust fit explains enough of its
    positive readings (see the module docstring), and may be rejected by the strategy
    (a false alarm), after which it claims no reading.

    Parameters
    ----------
    target_id : int
        1, 2, ... in order of detection.
    now_s : float
        Time of the first positive reading, simulated seconds.
    north_m, east_m, fitness : float
        That reading.
    grid : ChromosomeGrid
        The chromosome grid (for the best guess).
    config : SearchConfig
        Radii, detection threshold and the pinpoint criterion.
    supported : bool
        Whether that reading is supported (see the module docstring); if not, the first
        supported positive reading replaces it as the best guess.
    """

    def __init__(
        self,
        target_id: int,
        now_s: float,
        north_m: float,
        east_m: float,
        fitness: float,
        grid: ChromosomeGrid,
        config: SearchConfig,
        supported: bool = True,
    ) -> None:
        self.target_id = target_id
        self.first_detected_s = now_s
        self.pinpointed_s: float | None = None
        self.best = BestGuess(grid.encode(north_m, east_m), fitness, north_m, east_m)
        self.fit: CentreFit | None = None
        self.n_positive = 1
        self.confirmed = False
        self.rejected = False
        self.last_positive_s = now_s
        self._best_supported = supported
        self._grid = grid
        self._config = config
        self._north_m = [north_m]
        self._east_m = [east_m]
        self._fitness = [fitness]
        self._history: deque[tuple[float, float]] = deque(maxlen=config.pinpoint.stable_count)
        self._last_fit_s = -math.inf
        self._fresh = True
        self._passes = 0
        self._bearing_gap_rad = 2.0 * math.pi
        self._ambiguity_m = 0.0
        self._reach_m = 0.0
        self._update_reach()
        empty = np.empty(0)
        self._fit_readings: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] = (
            empty,
            empty,
            empty,
        )
        self._radius_check: RadiusCheck | None = None

    @property
    def role(self) -> str:
        """Role name of the vehicles pinpointing this target."""
        return f"pinpoint t{self.target_id}"

    def centre(self) -> tuple[float, float]:
        """Current estimate of the centre: the fit if any, else the best reading's position."""
        if self.fit is None:
            return self.best.north_m, self.best.east_m
        return self.fit.north_m, self.fit.east_m

    def sigma_m(self) -> float:
        """Uncertainty of :meth:`centre`, metres.

        The detection range before any fit; then the fit's 1-sigma error, or, while the
        positive readings all lie on one side of the estimate (bearing gap of pi or more,
        as along a single straight pass), at least the distance to its mirror image across
        them, the other centre that fits them about as well.
        """
        if self.fit is None:
            return self._config.detection_range_m
        return max(self.fit.sigma_m, self._ambiguity_m)

    def reach_m(self) -> float:
        """How far the centre can be from the best reading, metres.

        A reading of fitness f puts the centres at the distance d(f) the fitness law
        gives (:func:`~gcs.search.estimator.distance_for_fitness_m`), plus a noise
        margin. The bound rests on the best reading alone, not on the fit, so it holds
        even while the fit is still wrong.
        """
        return self._reach_m

    def _update_reach(self) -> None:
        # Cached: claims() runs for every reading and every target.
        config = self._config
        self._reach_m = _REACH_MARGIN_M + distance_for_fitness_m(
            self.best.fitness, config.scan_radius_m, config.target_radius_m
        )

    def claims(self, north_m: float, east_m: float) -> bool:
        """Whether a reading there can concern this target.

        The sensor reads a target only within the detection range R of its centre,
        which lies within :meth:`reach_m` of the best reading: a reading farther than
        R plus that reach from the best reading cannot be of this target. Positive
        readings outside every target's claim are new targets; zero readings inside
        a claim constrain the fit.
        """
        return math.hypot(north_m - self.best.north_m, east_m - self.best.east_m) <= (
            self._config.detection_range_m + self.reach_m()
        )

    def distance_m(self, north_m: float, east_m: float) -> float:
        """Distance from the centre estimate to a point, metres."""
        c_north, c_east = self.centre()
        return math.hypot(north_m - c_north, east_m - c_east)

    def good_for_passes(self) -> bool:
        """Whether the fit is finer than the grid (sigma below half a grid spacing)."""
        spacing_m = min(self._grid.spacing_north_m, self._grid.spacing_east_m)
        return self.fit is not None and self.fit.sigma_m < 0.5 * spacing_m

    def next_pass_direction_rad(self) -> float:
        """Direction of the next pass across this target (shared by its pinpointers)."""
        self._passes += 1
        return (self._passes * _PASS_STEP_RAD) % math.pi

    def add_reading(
        self,
        now_s: float,
        vehicle_id: int,
        north_m: float,
        east_m: float,
        fitness: float,
        supported: bool = True,
    ) -> BestGuessUpdate | None:
        """Attribute a reading to this target; report a move of the best guess, if any.

        An unsupported reading (see the module docstring) counts and joins the fit, but
        does not move the best guess.
        """
        positive = fitness > self._config.detection_fitness
        if positive:
            self.n_positive += 1
            self.last_positive_s = now_s
        if self.pinpointed_s is None:
            self._north_m.append(north_m)
            self._east_m.append(east_m)
            self._fitness.append(fitness)
            self._fresh = True
        if not positive or not supported:
            return None
        if self._best_supported:
            best = improve_best_guess(self.best, self._grid, north_m, east_m, fitness)
        else:
            best = BestGuess(self._grid.encode(north_m, east_m), fitness, north_m, east_m)
            self._best_supported = True
        moved = best.code != self.best.code
        if best is not self.best:
            self.best = best
            self._update_reach()
        if not moved:
            return None
        return BestGuessUpdate(now_s, self.target_id, vehicle_id, best.code, best.fitness)

    def refit(self, now_s: float) -> EstimateUpdate | None:
        """Re-estimate the centre if new readings came in and the interval has passed.

        Returns the update, or None when no fit was due or the fit was discarded.
        """
        criterion = self._config.pinpoint
        if (
            self.pinpointed_s is not None
            or not self._fresh
            or now_s - self._last_fit_s < criterion.estimate_interval_s
        ):
            return None
        f = np.asarray(self._fitness)
        positive = f > self._config.detection_fitness
        if np.count_nonzero(positive) < 3:
            return None
        pn, pe = np.asarray(self._north_m), np.asarray(self._east_m)
        centre = self.centre()
        # The claim shrinks as the best fitness rises: zero readings it no longer covers
        # cannot constrain any possible centre, and dropping them keeps the fit small.
        near = np.flatnonzero(
            positive
            | (
                np.hypot(pn - self.best.north_m, pe - self.best.east_m)
                <= self._config.detection_range_m + self.reach_m()
            )
        )
        if near.size > _MAX_FIT_READINGS:
            near = near[np.linspace(0, near.size - 1, _MAX_FIT_READINGS).astype(np.int64)]
        starts = [centre]
        if self.fit is None:
            weights = f[positive]
            starts.append(
                (
                    float(np.dot(weights, pn[positive]) / weights.sum()),
                    float(np.dot(weights, pe[positive]) / weights.sum()),
                )
            )
        if self._ambiguity_m > 0.0 or self.fit is None:
            starts.append(principal_mirror(*centre, pn[positive], pe[positive]))
        if self.fit is None:
            distance_m = distance_for_fitness_m(
                self.best.fitness, self._config.scan_radius_m, self._config.target_radius_m
            )
            starts.extend(
                abeam_points(
                    self.best.north_m, self.best.east_m, distance_m, pn[positive], pe[positive]
                )
            )
        robust = robust_fit_centre(
            pn[near],
            pe[near],
            f[near],
            self._config.scan_radius_m,
            self._config.target_radius_m,
            starts,
            self._config.fitness_noise_floor,
            self._config.outlier_fitness,
        )
        fit = robust.fit
        self._last_fit_s = now_s
        self._fresh = False
        # A fit beyond the reach of the best reading is discarded: the previous estimate
        # stands. One the readings do not pin down is discarded too, but it can still
        # confirm the target: it explains the readings, only not yet where it is.
        if math.dist((fit.north_m, fit.east_m), (self.best.north_m, self.best.east_m)) > (
            self.reach_m()
        ):
            return None
        if robust.explained_positive >= self._config.confirmation.positive_readings:
            self.confirmed = True
        if not math.isfinite(fit.sigma_m):
            return None
        self.fit = fit
        kept = near[robust.inlier]
        # The radius check sees every reading: a target of another size misfits many
        # readings by more than the outlier threshold, and those are its evidence.
        self._fit_readings = (pn[near], pe[near], f[near])
        self._radius_check = None
        self._history.append(self.centre())
        # Outliers say nothing of where the target is (the bearing gap and mirror too).
        inlier_positive = np.zeros(f.size, dtype=bool)
        inlier_positive[kept] = True
        inlier_positive &= positive
        if np.count_nonzero(inlier_positive) < 3:
            inlier_positive = positive
        pos_n, pos_e = pn[inlier_positive], pe[inlier_positive]
        self._bearing_gap_rad = max_bearing_gap_rad(fit.north_m, fit.east_m, pos_n, pos_e)
        self._ambiguity_m = (
            0.0
            if self._bearing_gap_rad < math.pi
            else math.dist(self.centre(), principal_mirror(*self.centre(), pos_n, pos_e))
        )
        return EstimateUpdate(
            now_s, self.target_id, fit.north_m, fit.east_m, self.sigma_m(), self.n_positive
        )

    def contradicted(self, max_step_f_per_m: float) -> bool:
        """Whether the zero readings around every positive reading rule a target out.

        Two readings ``d`` metres apart differ in exact fitness by at most
        ``max_step_f_per_m * d``: a positive reading ``f`` with two zero readings within
        ``(f - outlier_fitness) / max_step_f_per_m`` of it needs both zeros to be misses
        (or itself a false alarm). A detection whose positive readings are all so
        contradicted is a false alarm, with no second look needed.
        """
        f = np.asarray(self._fitness)
        pn, pe = np.asarray(self._north_m), np.asarray(self._east_m)
        positive = f > self._config.detection_fitness
        zero_n, zero_e = pn[~positive], pe[~positive]
        for n, e, value in zip(pn[positive], pe[positive], f[positive], strict=True):
            reach_m = (value - self._config.outlier_fitness) / max_step_f_per_m
            if np.count_nonzero(np.hypot(zero_n - n, zero_e - e) < reach_m) < 2:
                return False
        return True

    def meets_pinpoint_criterion(self) -> bool:
        """Whether the estimate is stable enough to count as pinpointed (see PinpointCriterion)."""
        criterion = self._config.pinpoint
        if (
            not self.confirmed
            or self.fit is None
            or self.n_positive < criterion.min_positive_readings
        ):
            return False
        if self.fit.sigma_m > criterion.max_sigma_m:
            return False
        if len(self._history) < criterion.stable_count:
            return False
        latest = self._history[-1]
        if any(math.dist(h, latest) > criterion.stable_m for h in self._history):
            return False
        if self._bearing_gap_rad >= math.radians(criterion.max_bearing_gap_deg):
            return False
        return self.model_explains_readings()

    def model_explains_readings(self) -> bool:
        """Whether the assumed target radius explains the fit's readings.

        It does if a fit with the radius free (:func:`~gcs.search.estimator.check_radius`)
        does not fit significantly better, or puts the centre within the pinpoint sigma of
        the fit's. A target of another size fits with a small sigma yet a systematic
        misfit, its centre off by about as much as the radius is: such a fit is never
        pinpointed. Computed once per fit, and only when asked (the pinpoint criterion
        asks last), as it costs a second fit.
        """
        if self.fit is None:
            return False
        if self._radius_check is None:
            north_m, east_m, fitness_values = self._fit_readings
            self._radius_check = check_radius(
                north_m,
                east_m,
                fitness_values,
                self._config.scan_radius_m,
                self._config.target_radius_m,
                self.fit,
                self._config.fitness_noise_floor,
            )
        check = self._radius_check
        criterion = self._config.pinpoint
        return (
            check.misfit_f <= criterion.max_radius_misfit_f
            or math.dist((check.north_m, check.east_m), self.centre())
            <= 0.5 * criterion.max_sigma_m
        )

    def estimate(self) -> TargetEstimate:
        """The public view of this target."""
        north_m, east_m = self.centre()
        return TargetEstimate(
            target_id=self.target_id,
            north_m=north_m,
            east_m=east_m,
            estimate_sigma_m=self.sigma_m(),
            first_detected_s=self.first_detected_s,
            pinpointed_s=self.pinpointed_s,
            best_fitness=self.best.fitness,
            best_code=self.best.code,
            n_readings=self.n_positive,
        )
