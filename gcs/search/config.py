"""Configuration of the search core, built from a mission's ``area:`` and ``search:`` sections."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from protocol.mission_file import Area, SearchSpec

STRATEGIES = ("paper", "adaptive", "lawnmower", "random")

#: The Puma's trim speed (the paper's 81.8 kt), the speed the vehicles search at, m/s.
TRIM_SPEED_MPS = 42.08
#: The Puma's default climb-rate limit (``CLIMB_RATE_MPS``), the vertical speed the
#: vehicles reach their altitude layers at, m/s.
CLIMB_RATE_MPS = 2.5
#: The turning circle planned with, as a multiple of speed / turn-rate limit: the heading
#: filter's lag opens the turn (the vehicle's own reachability check assumes as much).
TURN_RADIUS_MARGIN = 1.2


@dataclass(frozen=True)
class PinpointCriterion:
    """When a target's centre estimate counts as pinpointed (all must hold).

    Parameters
    ----------
    min_positive_readings : int
        Readings with fitness above the detection threshold that the fit rests on.
    max_sigma_m : float
        Largest allowed 1-sigma error of the estimate along its worst direction, metres
        (from the least-squares covariance, see :mod:`gcs.search.estimator`).
    max_bearing_gap_deg : float
        Largest allowed angular gap between the bearings from the estimate to the positive
        readings. Below 180 deg the estimate lies inside the readings' convex hull, which
        rules out the mirror ambiguity of readings taken along a single straight pass;
        150 deg asks for at least two clearly distinct pass directions.
    stable_count : int
        Number of successive estimates (one per `estimate_interval_s`) that must agree.
    stable_m : float
        Each of those estimates must lie within this distance of the latest, metres.
    estimate_interval_s : float
        Least interval between two re-estimates of a target, simulated seconds; it bounds
        the cost of the fit at the 5 Hz reading rate.
    max_radius_misfit_f : float
        Largest allowed F statistic of the assumed target radius against a fit with the
        radius free (:func:`gcs.search.estimator.check_radius`): about 1 when the model
        explains the readings, hundreds for a target of another size. A fit beyond it is
        pinpointed only if the free fit's centre lies within half `max_sigma_m` of its
        own (the robust fit, which drops the worst misfits, lies up to about 15 m from
        the free one for a 350 m target read as 250 m).
    """

    min_positive_readings: int = 10
    max_sigma_m: float = 15.0
    max_bearing_gap_deg: float = 150.0
    stable_count: int = 3
    stable_m: float = 15.0
    estimate_interval_s: float = 1.0
    max_radius_misfit_f: float = 25.0


@dataclass(frozen=True)
class ConfirmationRule:
    """When a detection counts as a target, and how a doubtful one is looked at again.

    Parameters
    ----------
    positive_readings : int
        Positive readings one robust fit must explain (inliers, inside the fitted
        target's detection range) before the swarm converges on a detection. A true
        target seen along a pass gives them within a second or two; a false alarm is one
        reading the zeros around it contradict.
    wait_s : float
        Simulated seconds without a positive reading on an unconfirmed detection before
        a searching vehicle is sent to look again.
    max_looks : int
        Looks flown at most; a detection is dropped after a look that brought no
        positive reading on it, or after the last look.
    """

    positive_readings: int = 5
    wait_s: float = 3.0
    max_looks: int = 3


@dataclass(frozen=True)
class SearchConfig:
    """Everything the search core needs, in the mission's units.

    Parameters
    ----------
    area : Area
        The search area.
    vehicle_ids : tuple of int
        MAVLink system ids of the fleet.
    strategy : str
        ``"paper"`` (taboo evolutionary search), ``"adaptive"`` (coverage-rate evolutionary
        search on flyable paths, :mod:`gcs.search.adaptive`), ``"lawnmower"`` or ``"random"``.
    seed : int
        The mission's seed; the caller seeds the generator it passes to
        :func:`gcs.search.make_strategy` with it.
    bits_per_axis : int
        Chromosome bits per axis (4: an 8-bit chromosome, a 16 x 16 grid).
    taboo_radius_m : float
        A candidate within this distance of a generated or searched point is rejected.
    acceptance_radius_m : float
        Waypoint acceptance radius, also the distance at which the strategy counts a
        waypoint as reached.
    pinpointers : int
        UAVs that converge on a detected target (3 of 4 in the paper).
    scan_radius_m, target_radius_m : float
        Radii of the primary sensor's scan circle and of the targets, metres.
    detection_fitness : float
        A reading is positive (a target is seen) when its fitness exceeds this; 0 as in
        the paper, raise it for a noisy sensor.
    fitness_noise_floor : float
        Least fitness noise (standard deviation) assumed by the estimator's covariance, so
        that noise-free readings do not claim a zero error.
    pinpoint : PinpointCriterion
        When an estimate counts as pinpointed.
    confirmation : ConfirmationRule
        When a detection counts as a target.
    outlier_fitness : float
        A reading whose fitness the robust fit misses by more than this is an outlier
        (a missed reading, a false alarm) and left out of the estimate: six standard
        deviations of a 0.05 fitness noise. Much lower, and the readings that show a
        target of another radius than assumed (a systematic misfit of 0.2 or so) are
        dropped as outliers, and it is pinpointed off its centre.
    sweep_leg_m : float
        Least distance from the end of a vehicle's plan to the next sweep point (ground the
        pattern left unseen), metres: twice the Puma's turning radius at trim (42 m/s at
        the 0.07 rad/s turn-rate limit, 600 m), so the point is outside both turning
        circles whatever the heading it arrives with.
    role_handover_s : float
        Mission seconds a vehicle must stay lost (after the link watchdog's 3 s) before
        its role and search points move to others; one heard again sooner keeps them.
    speed_mps : float
        The vehicles' cruise speed, m/s (the Puma's trim, 42.08 m/s).
    turn_rate_limit_radps : float
        The vehicles' turn-rate limit outside avoidance, rad/s (the heading filter's
        0.07 rad/s): with `speed_mps` it sets the turning radius the adaptive search
        plans with.
    starts_ne : tuple of (vehicle id, north_m, east_m)
        Where the mission starts each vehicle (``swarm.entry`` and ``spacing_m``); empty
        if not known. The adaptive search works its start's plans out from them while
        the station is built, before any vehicle flies.
    layers_m : tuple of (vehicle id, metres)
        Each vehicle's altitude layer above the mission altitude (:mod:`gcs.layers`);
        empty: all share one. The conflict probe leaves vehicles a layer apart alone.
    climb_rate_mps : float
        The vertical speed the vehicles reach their layers at, m/s.
    """

    area: Area
    vehicle_ids: tuple[int, ...]
    strategy: str = "paper"
    seed: int = 0
    bits_per_axis: int = 4
    taboo_radius_m: float = 200.0
    acceptance_radius_m: float = 200.0
    pinpointers: int = 3
    scan_radius_m: float = 250.0
    target_radius_m: float = 250.0
    detection_fitness: float = 0.0
    fitness_noise_floor: float = 0.01
    pinpoint: PinpointCriterion = field(default_factory=PinpointCriterion)
    confirmation: ConfirmationRule = field(default_factory=ConfirmationRule)
    outlier_fitness: float = 0.3
    sweep_leg_m: float = 1200.0
    role_handover_s: float = 10.0
    speed_mps: float = TRIM_SPEED_MPS
    turn_rate_limit_radps: float = 0.07
    starts_ne: tuple[tuple[int, float, float], ...] = ()
    layers_m: tuple[tuple[int, float], ...] = ()
    climb_rate_mps: float = CLIMB_RATE_MPS

    def __post_init__(self) -> None:
        if self.strategy not in STRATEGIES:
            raise ValueError(f"unknown strategy {self.strategy!r}, expected one of {STRATEGIES}")
        if not self.vehicle_ids or len(set(self.vehicle_ids)) != len(self.vehicle_ids):
            raise ValueError(f"vehicle ids must be distinct and non-empty, got {self.vehicle_ids}")
        if not 1 <= self.bits_per_axis <= 8:
            raise ValueError(f"bits_per_axis must be in 1..8, got {self.bits_per_axis}")
        if self.pinpointers < 1:
            raise ValueError(f"pinpointers must be >= 1, got {self.pinpointers}")

    @property
    def sweep_width_m(self) -> float:
        """W = 2 (scan radius + target radius): the width of ground a pass detects in, m."""
        return 2.0 * self.detection_range_m

    @property
    def detection_range_m(self) -> float:
        """Largest distance between the centres at which the fitness is positive, metres."""
        return self.scan_radius_m + self.target_radius_m

    @property
    def turn_radius_m(self) -> float:
        """Radius of the turns the searches plan at cruise speed, metres: ``speed /
        turn-rate limit`` (601 m for the Puma) widened by :data:`TURN_RADIUS_MARGIN`
        (721 m)."""
        return TURN_RADIUS_MARGIN * self.speed_mps / self.turn_rate_limit_radps

    def coverage_warnings(self) -> list[str]:
        """One line per setting that makes the chromosome grid too coarse for the sensor.

        Visiting every grid point covers the area only if every point of a cell is within
        the scan radius of the cell's centre (spacing at most sqrt(2) scan radii), and the
        taboo list skips only ground a reading has seen only if the taboo radius is at
        most the scan radius. Otherwise the search still ends only once the ground is
        covered (the strategies sweep what the grid left), but later. Each line names the
        mission key.
        """
        spacing_m = max(
            (self.area.north_m[1] - self.area.north_m[0]) / (1 << self.bits_per_axis),
            (self.area.east_m[1] - self.area.east_m[0]) / (1 << self.bits_per_axis),
        )
        warnings = []
        if spacing_m > math.sqrt(2.0) * self.scan_radius_m:
            warnings.append(
                f"search.bits_per_axis: {self.bits_per_axis} bits put the grid points "
                f"{spacing_m:.0f} m apart, more than the scan circle reaches "
                f"({math.sqrt(2.0) * self.scan_radius_m:.0f} m for scan radius "
                f"{self.scan_radius_m:g} m): the ground between them is swept after the grid"
            )
        if self.taboo_radius_m > self.scan_radius_m:
            warnings.append(
                f"search.taboo_radius_m: {self.taboo_radius_m:g} m is more than the scan radius "
                f"{self.scan_radius_m:g} m: grid points are tabooed over ground no reading saw, "
                "which is swept after the grid"
            )
        return warnings

    @classmethod
    def from_mission(
        cls,
        area: Area,
        search: SearchSpec,
        vehicle_ids: Sequence[int],
        starts_ne: Sequence[tuple[int, float, float]] = (),
        layers_m: Sequence[tuple[int, float]] = (),
    ) -> SearchConfig:
        """Build from a loaded mission's area and search sections (see protocol.mission_file),
        where its swarm section starts the vehicles and the layers they fly (`starts_ne`,
        `layers_m`, see the class)."""
        return cls(
            area=area,
            vehicle_ids=tuple(vehicle_ids),
            starts_ne=tuple(starts_ne),
            layers_m=tuple(layers_m),
            strategy=search.strategy,
            seed=search.seed,
            bits_per_axis=search.bits_per_axis,
            taboo_radius_m=search.taboo_radius_m,
            acceptance_radius_m=search.acceptance_radius_m,
            pinpointers=search.pinpointers,
            scan_radius_m=search.scan_radius_m,
            target_radius_m=search.target_radius_m,
        )
