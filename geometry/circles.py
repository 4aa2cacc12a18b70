"""Circle-circle overlap, the law behind the primary sensor's fitness (paper Eqn 3).

The law is written once, for one pair of circles (:func:`_overlap_one_m2`);
the array functions here are its compiled ufunc (:mod:`geometry.compiled`),
which the vehicles' sensor calls every step and the ground station's
estimator calls on every batch of readings.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from geometry.compiled import ufunc


def _overlap_one_m2(distance_m: float, radius_a_m: float, radius_b_m: float) -> float:
    d, ra, rb = abs(distance_m), radius_a_m, radius_b_m
    small, large = min(ra, rb), max(ra, rb)
    if d <= large - small:
        return math.pi * small * small
    if d >= ra + rb:
        return 0.0
    # Clipping guards acos against rounding just outside [-1, 1].
    ca = min(max((d * d + ra * ra - rb * rb) / (2.0 * d * ra), -1.0), 1.0)
    cb = min(max((d * d + rb * rb - ra * ra) / (2.0 * d * rb), -1.0), 1.0)
    k = (-d + ra + rb) * (d + ra - rb) * (d - ra + rb) * (d + ra + rb)
    return ra * ra * math.acos(ca) + rb * rb * math.acos(cb) - 0.5 * math.sqrt(max(k, 0.0))


_overlap_ufunc = ufunc("float64(float64, float64, float64)", _overlap_one_m2)


def overlap_area_m2(
    distance_m: ArrayLike, radius_a_m: ArrayLike, radius_b_m: ArrayLike
) -> NDArray[np.float64]:
    """Exact area of the intersection of two circles.

    Parameters
    ----------
    distance_m : array_like
        Distance between the centres, metres; any shape (its sign is ignored).
    radius_a_m, radius_b_m : array_like
        Radii of the two circles, metres, positive; broadcast against `distance_m`.

    Returns
    -------
    ndarray
        Overlap area in square metres, of the broadcast shape.
    """
    return np.asarray(_overlap_ufunc(distance_m, radius_a_m, radius_b_m), dtype=np.float64)


def fitness(
    distance_m: ArrayLike, scan_radius_m: ArrayLike, target_radius_m: ArrayLike
) -> NDArray[np.float64]:
    """Primary-sensor fitness: overlap area over target area, in [0, 1] (paper Eqn 3).

    Parameters
    ----------
    distance_m : array_like
        Distance from the scan-circle centre (under the vehicle) to the target centre, metres.
    scan_radius_m, target_radius_m : array_like
        Radii of the scan circle and of the target circle, metres; all three broadcast.
    """
    target_area_m2 = np.pi * np.square(np.asarray(target_radius_m, dtype=np.float64))
    return np.asarray(overlap_area_m2(distance_m, scan_radius_m, target_radius_m) / target_area_m2)
