"""Where a vehicle coming from outside enters the search area (its migration point).

A pure function of the area, the swarm's ids and the vehicle's start, so that the swarm
core, which sends the point, and the `adaptive` pattern, which plans each teammate's path
from where it will enter, agree on it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from protocol.mission_file import Area

#: Angle between neighbouring vehicles' approaches to the area, rad.
FAN_RAD = math.radians(10.0)


def migration_point(
    area: Area,
    vehicle_ids: Sequence[int],
    inset_m: float,
    vehicle_id: int,
    start: tuple[float, float],
) -> tuple[float, float]:
    """Where a vehicle enters the area: `inset_m` inside (one acceptance radius, so that
    reaching it means being in the area), the fleet's approaches fanned out.

    The nearest point of the area is one point for every vehicle coming from a corner;
    instead the k-th vehicle (in id order) of n heads ``(k - (n - 1) / 2)`` times
    :data:`FAN_RAD` right of the area's centre, to where that ray enters the area.
    Vehicles abreast in id order, as a swarm starts, fan out instead of converging.

    Parameters
    ----------
    area : Area
        The search area.
    vehicle_ids : sequence of int
        The swarm's ids (their order sets the fan).
    inset_m : float
        How far inside the area the point lies, metres.
    vehicle_id : int
        The vehicle entering.
    start : (north_m, east_m)
        Where it comes from.
    """
    ids = sorted(vehicle_ids)
    centre_n, centre_e = 0.5 * sum(area.north_m), 0.5 * sum(area.east_m)
    heading = (
        math.atan2(centre_e - start[1], centre_n - start[0])
        + (ids.index(vehicle_id) - 0.5 * (len(ids) - 1)) * FAN_RAD
    )
    d_n, d_e = math.cos(heading), math.sin(heading)
    # Where the ray first enters the area shrunk by the inset (slab method), if it does;
    # else the nearest point of that area.
    low_n, low_e = area.nearest_inside(-math.inf, -math.inf, inset_m)
    high_n, high_e = area.nearest_inside(math.inf, math.inf, inset_m)
    enter, leave = 0.0, math.inf
    for p, d, lo, hi in ((start[0], d_n, low_n, high_n), (start[1], d_e, low_e, high_e)):
        if d == 0.0:
            if not lo <= p <= hi:
                return area.nearest_inside(*start, inset_m)
            continue
        t1, t2 = (lo - p) / d, (hi - p) / d
        enter, leave = max(enter, min(t1, t2)), min(leave, max(t1, t2))
    if enter > leave:
        return area.nearest_inside(*start, inset_m)
    return area.nearest_inside(start[0] + enter * d_n, start[1] + enter * d_e, inset_m)
