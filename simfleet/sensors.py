"""What a vehicle perceives: the downward primary sensor and the two proximity sensors.

Primary sensor (paper Fig. 7, Eqn 3): a scan circle under the vehicle; its
fitness is the largest overlap area / target area over all targets.

Proximity sensors (paper Fig. 5): two forward-looking sectors, port covering
relative bearings [-SECTOR_HALF_ANGLE, 0] and starboard [0, +SECTOR_HALF_ANGLE]
from the nose, each with a range limit. They see the edge of an obstacle
circle: the range is the distance to the nearest point of the circle that
lies in the sector, and the sector alerts when that is within range. An
obstacle dead ahead is in both. The sensors cannot tell moving from static.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from geometry.angles import wrap_pi
from geometry.circles import fitness
from simfleet.world import Obstacles, Targets

#: Half-width of each sector, rad. 60 deg either side of the nose: wide enough
#: that an obstacle being passed stays in view until it is well abeam, so the
#: vehicle does not turn back into it; narrow enough to ignore what is beside it.
SECTOR_HALF_ANGLE_RAD = math.radians(60.0)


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
    best = np.zeros(north_m.shape)
    for tn, te, tr in zip(targets.north_m, targets.east_m, targets.radius_m, strict=True):
        distance = np.hypot(north_m - tn, east_m - te)
        # Vehicles usually share one scan radius: one vectorised call per distinct radius.
        for radius in np.unique(scan_radius_m):
            mine = scan_radius_m == radius
            best[mine] = np.maximum(best[mine], fitness(distance[mine], radius, tr))
    return best


@dataclass(frozen=True)
class ProximityReading:
    """Both sensors of every vehicle at one instant.

    Attributes
    ----------
    port_range_m, starboard_range_m : ndarray, shape (n,)
        Range to the nearest obstacle edge in each sector, metres; +inf when
        nothing is within range.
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
    def clear(n: int) -> ProximityReading:
        """Nothing in range for any of `n` vehicles."""
        return ProximityReading(np.full(n, np.inf), np.full(n, np.inf), any_alert=False)


def _sector_range_m(
    relative_bearing_rad: NDArray[np.float64],
    distance_m: NDArray[np.float64],
    radius_m: NDArray[np.float64],
    low_rad: float,
    high_rad: float,
) -> NDArray[np.float64]:
    """Distance to the nearest point of each circle within one sector, inf if none.

    If the centre's bearing is inside the sector the nearest point is straight
    toward the centre (d - r). Otherwise it lies on the nearer sector edge, a
    ray at angle alpha from the centre line, which meets the circle at
    d cos(alpha) - sqrt(r^2 - d^2 sin^2(alpha)) when it meets it at all.
    """
    inside = (relative_bearing_rad >= low_rad) & (relative_bearing_rad <= high_rad)
    edge = np.where(
        np.abs(wrap_pi(relative_bearing_rad - low_rad))
        < np.abs(wrap_pi(relative_bearing_rad - high_rad)),
        low_rad,
        high_rad,
    )
    alpha = wrap_pi(relative_bearing_rad - edge)
    miss = distance_m * np.sin(alpha)
    chord_sq = radius_m * radius_m - miss * miss
    along = distance_m * np.cos(alpha)
    ray_hit = (chord_sq >= 0.0) & (along > 0.0)
    ray_range = along - np.sqrt(np.maximum(chord_sq, 0.0))
    nearest = np.where(inside, distance_m - radius_m, np.where(ray_hit, ray_range, np.inf))
    # Inside the circle every direction is at range 0.
    return np.where(distance_m <= radius_m, 0.0, nearest)


def proximity(
    north_m: NDArray[np.float64],
    east_m: NDArray[np.float64],
    psi_rad: NDArray[np.float64],
    obstacles: Obstacles,
    time_s: float,
    range_m: NDArray[np.float64],
) -> ProximityReading:
    """Read both proximity sensors of every vehicle.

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
    d_north = centre_n[None, :] - north_m[:, None]
    d_east = centre_e[None, :] - east_m[:, None]
    distance = np.sqrt(d_north * d_north + d_east * d_east)
    radius = obstacles.radius_m[None, :]
    # Obstacles are sparse: mostly nothing is near, and then no sector geometry is needed.
    if (distance - radius).min() > range_m.max():
        return ProximityReading.clear(north_m.shape[0])
    bearing = wrap_pi(np.arctan2(d_east, d_north) - psi_rad[:, None])
    port = _sector_range_m(bearing, distance, radius, -SECTOR_HALF_ANGLE_RAD, 0.0).min(
        axis=1, initial=np.inf
    )
    starboard = _sector_range_m(bearing, distance, radius, 0.0, SECTOR_HALF_ANGLE_RAD).min(
        axis=1, initial=np.inf
    )
    port = np.where(port <= range_m, port, np.inf)
    starboard = np.where(starboard <= range_m, starboard, np.inf)
    return ProximityReading(
        port_range_m=port,
        starboard_range_m=starboard,
        any_alert=bool(np.isfinite(np.minimum(port, starboard)).any()),
    )
