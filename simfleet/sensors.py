"""What a vehicle perceives: the downward primary sensor and the two proximity sensors.

Primary sensor (paper Fig. 7, Eqn 3): a scan circle under the vehicle; its
fitness is the largest overlap area / target area over all targets. Exact by
default; a mission's ``world.sensor`` makes it err (:class:`NoisyPrimarySensor`).

Proximity sensors (paper Fig. 5): two forward-looking sectors, port covering
relative bearings [-SECTOR_HALF_ANGLE, 0] and starboard [0, +SECTOR_HALF_ANGLE]
from the nose, each with a range limit. They see the edge of an obstacle
circle: the range is the distance to the nearest point of the circle that
lies in the sector, and the sector alerts when that is within range. An
obstacle dead ahead is in both. The sensors cannot tell moving from static,
nor an obstacle from another aircraft: in a fleet each vehicle also sees the
others, as circles of :data:`VEHICLE_RADIUS_M` moving at their velocity
(the paper: "the possibility of a collision with an obstacle or another
aircraft"), within :data:`BEAM_HALF_HEIGHT_M` of their own altitude: the
obstacles (trees, masts, a flock) stand through every altitude the fleet flies,
another aircraft well above or below passes outside the beam.

The proximity geometry is written once per vehicle (:func:`_proximity_one`,
scalar); the fleet step calls its compiled kernel and :func:`proximity`
loops it over a fleet.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from geometry.angles import wrap_pi_one
from geometry.circles import fitness
from geometry.compiled import kernel
from simfleet.world import Obstacles, Targets

#: Half-width of each sector, rad: 90 deg, the sectors reach from the nose to
#: the beam. An obstacle being passed stays in view until it is abeam, so the
#: vehicle does not turn back into it; and another aircraft converging at a
#: shallow angle, which keeps a bearing of 90 deg less half the angle between the
#: tracks, is seen (at 60 deg every convergence under 60 deg went unseen).
SECTOR_HALF_ANGLE_RAD = math.radians(90.0)

#: Radius of the circle another Puma shows the proximity sensors, metres: its
#: main rotor is about 15 m across. Also the separation under which two
#: vehicles count as collided (half a rotor each).
VEHICLE_RADIUS_M = 7.5

#: Half the height of the proximity sensors' beam at range, metres (about
#: +-10 deg at 300 m): another vehicle further above or below is not seen. The
#: station's altitude layers (110 m apart) are vertical separation; without this
#: a vehicle turned for one passing a layer away and could turn into an obstacle.
BEAM_HALF_HEIGHT_M = 50.0


def scan_fitness(
    north_m: NDArray[np.float64],
    east_m: NDArray[np.float64],
    targets: Targets,
    scan_radius_m: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Primary-sensor fitness of each vehicle, the best over all targets.

    Parameters
    ----------
    north_m, east_m : ndarray, shape (n,)
        Vehicle positions (the scan circle's centre), metres.
    targets : Targets
        The target circles.
    scan_radius_m : ndarray, shape (n,)
        Each vehicle's scan-circle radius, metres.

    Returns
    -------
    ndarray, shape (n,)
        Fitness in [0, 1]; 0 where no target overlaps.
    """
    if not targets.radius_m.size:
        return np.zeros(north_m.shape)
    # One compiled call for every (vehicle, target) pair: it runs every step.
    distance_m = np.hypot(
        north_m[:, None] - targets.north_m[None, :], east_m[:, None] - targets.east_m[None, :]
    )
    per_target = fitness(distance_m, scan_radius_m[:, None], targets.radius_m[None, :])
    return np.asarray(per_target.max(axis=1))


@dataclass(frozen=True)
class SensorErrors:
    """How the primary sensor errs (a mission's ``world.sensor``).

    Parameters
    ----------
    fitness_noise_sd : float
        Standard deviation of the Gaussian noise on a reading that sees a target.
    detection_probability : float
        Chance that a reading that sees a target reports it, 0..1.
    false_alarm_rate_per_s : float
        False positives per second per vehicle, where no target is in view.
    """

    fitness_noise_sd: float
    detection_probability: float
    false_alarm_rate_per_s: float


#: Stream id of the sensor's generators, beside the run seed and the vehicle's id.
_SENSOR_STREAM = 0x5E4502


class NoisyPrimarySensor:
    """The primary sensor with errors: what each vehicle reads, given the exact fitness.

    A reading that sees a target (exact fitness above 0) is missed (reads 0) with
    probability ``1 - detection_probability``, else it reads the fitness plus Gaussian
    noise, clipped to [0, 1]. A reading that sees none is a false positive at
    ``false_alarm_rate_per_s`` (probability ``1 - exp(-rate * interval)`` per reading),
    reading a fitness uniform in (0, 1]: each false alarm is one reading, independent of
    the ones before it. Every vehicle draws from its own generator, seeded by the run
    seed and its system id, so its readings do not depend on how a fleet is split over
    processes; the same fleet run reads the same.

    Parameters
    ----------
    errors : SensorErrors
        The error model.
    run_seed : int
        The run's seed.
    system_ids : sequence of int
        The vehicles' MAVLink system ids, in fleet order.
    """

    def __init__(self, errors: SensorErrors, run_seed: int, system_ids: Sequence[int]) -> None:
        self.errors = errors
        self._rngs = [np.random.default_rng([run_seed, _SENSOR_STREAM, s]) for s in system_ids]
        self._read_at_s = math.nan
        self._last: NDArray[np.float64] = np.zeros(len(system_ids))

    def read(
        self, time_s: float, exact: NDArray[np.float64], interval_s: float
    ) -> NDArray[np.float64]:
        """Each vehicle's reading at `time_s` of an exact fitness, one draw per instant.

        Parameters
        ----------
        time_s : float
            Simulation time, seconds: a second call at the same time returns the same
            readings (a snapshot may be taken more than once per step).
        exact : ndarray, shape (n,)
            The exact fitness of each vehicle (:func:`scan_fitness`).
        interval_s : float
            Time the reading stands for, seconds (the step), for the false-alarm rate.
        """
        if time_s == self._read_at_s:
            return self._last
        errors = self.errors
        false_alarm_p = -math.expm1(-errors.false_alarm_rate_per_s * interval_s)
        out = np.empty(exact.shape)
        for i, (rng, f) in enumerate(zip(self._rngs, exact.tolist(), strict=True)):
            # Three draws per reading whatever happens, so a vehicle's stream of draws
            # (and every reading after) does not depend on where it flew.
            u_detect, u_value = rng.random(2)
            noise = errors.fitness_noise_sd * rng.standard_normal()
            if f > 0.0:
                seen = u_detect < errors.detection_probability
                out[i] = min(max(f + noise, 0.0), 1.0) if seen else 0.0
            else:
                out[i] = 1.0 - u_value if u_detect < false_alarm_p else 0.0
        self._read_at_s = time_s
        self._last = out
        return out


@dataclass(frozen=True)
class ProximityReading:
    """Both sensors of every vehicle at one instant.

    Attributes
    ----------
    port_range_m, starboard_range_m : ndarray, shape (n,)
        Range to the nearest obstacle edge in each sector, metres; +inf when
        nothing is within range, NaN before the first reading.
    """

    port_range_m: NDArray[np.float64]
    starboard_range_m: NDArray[np.float64]
    any_alert: bool

    @property
    def port_alert(self) -> NDArray[np.bool_]:
        """True where the port sector sees an obstacle."""
        return np.asarray(np.isfinite(self.port_range_m))

    @property
    def starboard_alert(self) -> NDArray[np.bool_]:
        """True where the starboard sector sees an obstacle."""
        return np.asarray(np.isfinite(self.starboard_range_m))

    @staticmethod
    def of(
        port_range_m: NDArray[np.float64], starboard_range_m: NDArray[np.float64]
    ) -> ProximityReading:
        """A reading from both sectors' ranges (inf where clear)."""
        return ProximityReading(
            port_range_m,
            starboard_range_m,
            any_alert=bool(np.isfinite(np.minimum(port_range_m, starboard_range_m)).any()),
        )

    @staticmethod
    def unread(n: int) -> ProximityReading:
        """No reading yet for any of `n` vehicles: NaN ranges, no alert."""
        return ProximityReading(np.full(n, np.nan), np.full(n, np.nan), any_alert=False)


def _sector_range_m(
    relative_bearing_rad: float,
    distance_m: float,
    radius_m: float,
    low_rad: float,
    high_rad: float,
) -> float:
    """Distance to the nearest point of a circle within one sector, inf if none.

    If the centre's bearing is inside the sector the nearest point is straight
    toward the centre (d - r). Otherwise it lies on the nearer sector edge, a
    ray at angle alpha from the centre line, which meets the circle at
    d cos(alpha) - sqrt(r^2 - d^2 sin^2(alpha)) when it meets it at all.
    """
    if distance_m <= radius_m:
        return 0.0  # inside the circle every direction is at range 0
    if low_rad <= relative_bearing_rad <= high_rad:
        return distance_m - radius_m
    nearer_low = abs(wrap_pi_one(relative_bearing_rad - low_rad)) < abs(
        wrap_pi_one(relative_bearing_rad - high_rad)
    )
    alpha = wrap_pi_one(relative_bearing_rad - (low_rad if nearer_low else high_rad))
    miss = distance_m * math.sin(alpha)
    chord_sq = radius_m * radius_m - miss * miss
    along = distance_m * math.cos(alpha)
    if chord_sq >= 0.0 and along > 0.0:
        return along - math.sqrt(chord_sq)
    return math.inf


_sector_range_kernel = kernel(_sector_range_m)


def _proximity_one(
    north_m: float,
    east_m: float,
    psi_rad: float,
    centre_north_m: NDArray[np.float64],
    centre_east_m: NDArray[np.float64],
    radius_m: NDArray[np.float64],
    range_m: float,
) -> tuple[float, float]:
    """(port, starboard) range of one vehicle, metres; inf when nothing is within range."""
    port = math.inf
    starboard = math.inf
    for j in range(radius_m.shape[0]):
        d_north = centre_north_m[j] - north_m
        d_east = centre_east_m[j] - east_m
        # Obstacles are sparse, and no point of a circle is nearer than d - r.
        reach = range_m + radius_m[j]
        distance_sq = d_north * d_north + d_east * d_east
        if distance_sq > reach * reach:
            continue
        distance = math.sqrt(distance_sq)
        bearing = wrap_pi_one(math.atan2(d_east, d_north) - psi_rad)
        port = min(
            port, _sector_range_kernel(bearing, distance, radius_m[j], -SECTOR_HALF_ANGLE_RAD, 0.0)
        )
        starboard = min(
            starboard,
            _sector_range_kernel(bearing, distance, radius_m[j], 0.0, SECTOR_HALF_ANGLE_RAD),
        )
    return (
        port if port <= range_m else math.inf,
        starboard if starboard <= range_m else math.inf,
    )


proximity_kernel = kernel(_proximity_one)


@kernel
def _proximity_rows(
    north_m: NDArray[np.float64],
    east_m: NDArray[np.float64],
    psi_rad: NDArray[np.float64],
    centre_north_m: NDArray[np.float64],
    centre_east_m: NDArray[np.float64],
    radius_m: NDArray[np.float64],
    range_m: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    n = north_m.shape[0]
    port = np.empty(n)
    starboard = np.empty(n)
    for i in range(n):
        port[i], starboard[i] = proximity_kernel(
            north_m[i],
            east_m[i],
            psi_rad[i],
            centre_north_m,
            centre_east_m,
            radius_m,
            range_m[i],
        )
    return port, starboard


def proximity(
    north_m: NDArray[np.float64],
    east_m: NDArray[np.float64],
    psi_rad: NDArray[np.float64],
    obstacles: Obstacles,
    time_s: float,
    range_m: NDArray[np.float64],
) -> ProximityReading:
    """Read both proximity sensors of every vehicle, obstacles only (the fleet step
    adds the other vehicles, :func:`simfleet.sim.fly`).

    Parameters
    ----------
    north_m, east_m, psi_rad : ndarray, shape (n,)
        Vehicle positions (metres) and headings (rad).
    obstacles : Obstacles
        Obstacle circles; their centres are taken at `time_s`.
    time_s : float
        Simulation time, seconds.
    range_m : ndarray, shape (n,)
        Each vehicle's sensor range, metres.
    """
    centre_n, centre_e = obstacles.centres_at(time_s)
    port, starboard = _proximity_rows(
        np.ascontiguousarray(north_m, dtype=np.float64),
        np.ascontiguousarray(east_m, dtype=np.float64),
        np.ascontiguousarray(psi_rad, dtype=np.float64),
        centre_n,
        centre_e,
        obstacles.radius_m,
        np.ascontiguousarray(range_m, dtype=np.float64),
    )
    return ProximityReading.of(port, starboard)
