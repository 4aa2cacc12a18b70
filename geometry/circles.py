"""Circle-circle overlap, the law behind the primary sensor's fitness (paper Eqn 3)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def overlap_area_m2(
    distance_m: ArrayLike, radius_a_m: ArrayLike, radius_b_m: ArrayLike
) -> NDArray[np.float64]:
    """Exact area of the intersection of two circles.

    Parameters
    ----------
    distance_m : array_like
        Distance between the centres, metres; any shape, non-negative.
    radius_a_m, radius_b_m : array_like
        Radii of the two circles, metres, positive; broadcast against `distance_m`.

    Returns
    -------
    ndarray
        Overlap area in square metres, of the broadcast shape.
    """
    d, ra, rb = np.broadcast_arrays(
        np.abs(np.asarray(distance_m, dtype=np.float64)),
        np.asarray(radius_a_m, dtype=np.float64),
        np.asarray(radius_b_m, dtype=np.float64),
    )
    small, large = np.minimum(ra, rb), np.maximum(ra, rb)
    area = np.zeros(d.shape)
    inside = d <= large - small
    area[inside] = np.pi * small[inside] ** 2
    lens = (~inside) & (d < ra + rb)
    if np.any(lens):
        dl, ral, rbl = d[lens], ra[lens], rb[lens]
        # Clipping guards arccos against rounding just outside [-1, 1].
        ca = np.clip((dl * dl + ral * ral - rbl * rbl) / (2.0 * dl * ral), -1.0, 1.0)
        cb = np.clip((dl * dl + rbl * rbl - ral * ral) / (2.0 * dl * rbl), -1.0, 1.0)
        k = (-dl + ral + rbl) * (dl + ral - rbl) * (dl - ral + rbl) * (dl + ral + rbl)
        area[lens] = (
            ral * ral * np.arccos(ca)
            + rbl * rbl * np.arccos(cb)
            - 0.5 * np.sqrt(np.maximum(k, 0.0))
        )
    return area


def fitness(
    distance_m: ArrayLike, scan_radius_m: ArrayLike, target_radius_m: float
) -> NDArray[np.float64]:
    """Primary-sensor fitness: overlap area over target area, in [0, 1] (paper Eqn 3).

    Parameters
    ----------
    distance_m : array_like
        Distance from the scan-circle centre (under the vehicle) to the target centre, metres.
    scan_radius_m : array_like
        Radius of the scan circle, metres; broadcast against `distance_m`.
    target_radius_m : float
        Radius of the target circle, metres.
    """
    target_area = np.pi * float(target_radius_m) ** 2
    return overlap_area_m2(distance_m, scan_radius_m, target_radius_m) / target_area
