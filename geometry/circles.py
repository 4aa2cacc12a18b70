"""Circle-circle overlap, the law behind the primary sensor's fitness (paper Eqn 3)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def overlap_area_m2(
    distance_m: ArrayLike, radius_a_m: float, radius_b_m: float
) -> NDArray[np.float64]:
    """Exact area of the intersection of two circles.

    Parameters
    ----------
    distance_m : array_like
        Distance between the centres, metres; any shape, non-negative.
    radius_a_m, radius_b_m : float
        Radii of the two circles, metres, positive.

    Returns
    -------
    ndarray
        Overlap area in square metres, same shape as `distance_m`.
    """
    d = np.abs(np.asarray(distance_m, dtype=np.float64))
    ra, rb = float(radius_a_m), float(radius_b_m)
    small, large = min(ra, rb), max(ra, rb)
    area = np.zeros_like(d)
    inside = d <= large - small
    area[inside] = np.pi * small * small
    lens = (~inside) & (d < ra + rb)
    if np.any(lens):
        dl = d[lens]
        # Clipping guards arccos against rounding just outside [-1, 1].
        ca = np.clip((dl * dl + ra * ra - rb * rb) / (2.0 * dl * ra), -1.0, 1.0)
        cb = np.clip((dl * dl + rb * rb - ra * ra) / (2.0 * dl * rb), -1.0, 1.0)
        k = (-dl + ra + rb) * (dl + ra - rb) * (dl - ra + rb) * (dl + ra + rb)
        area[lens] = (
            ra * ra * np.arccos(ca) + rb * rb * np.arccos(cb) - 0.5 * np.sqrt(np.maximum(k, 0.0))
        )
    return area


def fitness(
    distance_m: ArrayLike, scan_radius_m: float, target_radius_m: float
) -> NDArray[np.float64]:
    """Primary-sensor fitness: overlap area over target area, in [0, 1] (paper Eqn 3).

    Parameters
    ----------
    distance_m : array_like
        Distance from the scan-circle centre (under the vehicle) to the target centre, metres.
    scan_radius_m, target_radius_m : float
        Radii of the scan circle and of the target circle, metres.
    """
    target_area = np.pi * float(target_radius_m) ** 2
    return overlap_area_m2(distance_m, scan_radius_m, target_radius_m) / target_area
