"""Least-squares estimate of a target's centre from fitness readings.

The primary sensor's fitness is a known function of the distance between the scan
centre (under the vehicle) and the target centre, ``geometry.circles.fitness``. Given
readings ``f_i`` at positions ``p_i`` the centre ``c`` minimises

    sum_i (fitness(|p_i - c|) - f_i)**2

Zero readings take part unchanged: their residual is zero wherever ``c`` is farther than
the detection range (scan plus target radius) from ``p_i`` and grows if the estimate
wanders closer, so they act as one-sided constraints that push the estimate away from
where the sensor saw nothing (they break the mirror ambiguity of a single pass).

A sensor that errs (a missed reading reads 0, a false alarm reads a fitness where there
is nothing) leaves readings the model cannot explain, whose squared residuals would drag
the estimate. :func:`robust_fit_centre` therefore fits with a soft-L1 loss first (an
outlier's pull is bounded), drops the readings whose residual there exceeds an outlier
threshold, and fits the rest by least squares (:func:`fit_centre`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from geometry.circles import fitness


@dataclass(frozen=True)
class CentreFit:
    """A least-squares centre estimate.

    Parameters
    ----------
    north_m, east_m : float
        The estimated centre, metres.
    sigma_m : float
        1-sigma error along the worst direction, metres: the square root of the largest
        eigenvalue of ``s**2 (J^T J)^-1``, with ``s**2`` the residual variance (floored)
        and ``J`` the Jacobian at the solution; infinite when the readings do not fix
        the centre (``J^T J`` singular).
    rms_residual : float
        Root mean square residual fitness at the solution over the informative readings
        (positive, or zero but predicted positive).
    """

    north_m: float
    east_m: float
    sigma_m: float
    rms_residual: float


def _best_fit(
    pn: NDArray[np.float64],
    pe: NDArray[np.float64],
    f: NDArray[np.float64],
    scan_radius_m: float,
    target_radius_m: float,
    starts: list[tuple[float, float]],
    loss: str = "linear",
    f_scale: float = 1.0,
) -> Any:
    """The lowest-cost ``least_squares`` result of the readings' fit over all `starts`."""

    def residuals(c: NDArray[np.float64]) -> NDArray[np.float64]:
        d = np.hypot(pn - c[0], pe - c[1])
        return fitness(d, scan_radius_m, target_radius_m) - f

    def jacobian(c: NDArray[np.float64]) -> NDArray[np.float64]:
        return _jacobian(c, pn, pe, scan_radius_m, target_radius_m)

    return min(
        (
            least_squares(
                residuals,
                np.asarray(s, dtype=np.float64),
                jac=jacobian,
                x_scale=100.0,
                loss=loss,
                f_scale=f_scale,
            )
            for s in starts
        ),
        key=lambda r: float(r.cost),
    )


def fit_centre(
    north_m: ArrayLike,
    east_m: ArrayLike,
    fitness_values: ArrayLike,
    scan_radius_m: float,
    target_radius_m: float,
    starts: list[tuple[float, float]],
    fitness_noise_floor: float,
) -> CentreFit:
    """Estimate a target's centre from readings by nonlinear least squares.

    Parameters
    ----------
    north_m, east_m, fitness_values : array_like
        The readings: positions (metres) and fitness (0..1), equal lengths, at least 3.
    scan_radius_m, target_radius_m : float
        Radii of the scan and target circles, metres.
    starts : list of (north_m, east_m)
        Initial guesses; the fit runs from each and keeps the lowest cost, since the
        cost has a local minimum at the mirror image of the centre across a straight pass.
    fitness_noise_floor : float
        Least residual standard deviation used for `sigma_m`.

    Returns
    -------
    CentreFit
    """
    pn = np.asarray(north_m, dtype=np.float64)
    pe = np.asarray(east_m, dtype=np.float64)
    f = np.asarray(fitness_values, dtype=np.float64)
    if pn.size < 3 or not starts:
        raise ValueError("a centre fit needs at least 3 readings and one start")

    best = _best_fit(pn, pe, f, scan_radius_m, target_radius_m, starts)
    residual = np.asarray(best.fun)
    # Zero readings out of range fit exactly whatever the centre: counting them would
    # dilute the residual variance, so it comes from the informative readings only.
    informative = (f > 0.0) | (residual != 0.0)
    dof = max(int(np.count_nonzero(informative)) - 2, 1)
    variance = max(float(np.sum(residual[informative] ** 2)) / dof, fitness_noise_floor**2)
    return CentreFit(
        north_m=float(best.x[0]),
        east_m=float(best.x[1]),
        sigma_m=_worst_sigma_m(np.asarray(best.jac), variance),
        rms_residual=math.sqrt(float(np.mean(residual[informative] ** 2)))
        if informative.any()
        else 0.0,
    )


@dataclass(frozen=True)
class RobustFit:
    """A centre estimate with the readings it rejected as outliers.

    Parameters
    ----------
    fit : CentreFit
        Least-squares fit of the inliers, from the robust solution.
    inlier : ndarray of bool
        Per reading (in the order given): its residual at the robust solution is within
        the outlier threshold.
    explained_positive : int
        Positive readings that are inliers and that the fit predicts positive (the
        estimate is within the detection range of them): how many readings agree on
        this one target.
    """

    fit: CentreFit
    inlier: NDArray[np.bool_]
    explained_positive: int


def robust_fit_centre(
    north_m: ArrayLike,
    east_m: ArrayLike,
    fitness_values: ArrayLike,
    scan_radius_m: float,
    target_radius_m: float,
    starts: list[tuple[float, float]],
    fitness_noise_floor: float,
    outlier_fitness: float,
) -> RobustFit:
    """Estimate a target's centre from readings some of which may be wrong.

    From each start a soft-L1 fit (scale `outlier_fitness`) keeps the lowest robust
    cost; readings whose residual there exceeds `outlier_fitness` are
    rejected, and the rest are fitted by :func:`fit_centre` from the robust solution.
    For readings the model explains exactly both fits meet at the same centre, so an
    exact sensor's estimate is what plain least squares gives.

    Parameters
    ----------
    north_m, east_m, fitness_values : array_like
        The readings: positions (metres) and fitness (0..1), equal lengths, at least 3.
    scan_radius_m, target_radius_m : float
        Radii of the scan and target circles, metres.
    starts : list of (north_m, east_m)
        Initial guesses (see :func:`fit_centre`).
    fitness_noise_floor : float
        Least residual standard deviation used for the error estimate.
    outlier_fitness : float
        Largest residual fitness of a reading kept; also the soft-L1 loss's scale, beyond
        which a residual's pull stops growing.

    Returns
    -------
    RobustFit
        The inliers' fit; if fewer than 3 readings are inliers, the fit of them all.
    """
    pn = np.asarray(north_m, dtype=np.float64)
    pe = np.asarray(east_m, dtype=np.float64)
    f = np.asarray(fitness_values, dtype=np.float64)
    if pn.size < 3 or not starts:
        raise ValueError("a centre fit needs at least 3 readings and one start")

    best = _best_fit(
        pn, pe, f, scan_radius_m, target_radius_m, starts, loss="soft_l1", f_scale=outlier_fitness
    )
    centre = (float(best.x[0]), float(best.x[1]))
    inlier = np.abs(np.asarray(best.fun)) <= outlier_fitness
    if np.count_nonzero(inlier) < 3:
        inlier = np.ones(pn.size, dtype=bool)
    fit = fit_centre(
        pn[inlier],
        pe[inlier],
        f[inlier],
        scan_radius_m,
        target_radius_m,
        [centre],
        fitness_noise_floor,
    )
    in_range = np.hypot(pn - fit.north_m, pe - fit.east_m) < scan_radius_m + target_radius_m
    return RobustFit(
        fit=fit,
        inlier=inlier,
        explained_positive=int(np.count_nonzero(inlier & (f > 0.0) & in_range)),
    )


@dataclass(frozen=True)
class RadiusCheck:
    """The readings fitted again with the target's radius free, against the assumed radius.

    Parameters
    ----------
    misfit_f : float
        F statistic of the assumed radius: ``(RSS_assumed - RSS_free) / s**2`` with ``s**2``
        the free fit's residual variance (floored at the noise floor squared). About 1
        when the assumed radius is right (the extra parameter takes out one noise
        variance); a target of another size leaves a systematic misfit the free radius
        removes, and F runs into the hundreds.
    north_m, east_m, radius_m : float
        The free fit's centre and target radius, metres.
    """

    misfit_f: float
    north_m: float
    east_m: float
    radius_m: float


def check_radius(
    north_m: ArrayLike,
    east_m: ArrayLike,
    fitness_values: ArrayLike,
    scan_radius_m: float,
    target_radius_m: float,
    fit: CentreFit,
    fitness_noise_floor: float,
) -> RadiusCheck:
    """Whether the assumed target radius explains the readings a fit was made on.

    The rms residual alone cannot tell: sensor noise of 0.05 leaves as large a residual
    as a 300 m target fitted as a 250 m one (whose centre is then 46 m off, 110 m for a
    350 m target, with a sigma of a few metres). A second fit with the radius free, from
    the fit's centre and the assumed radius, can (see :class:`RadiusCheck`).

    Parameters
    ----------
    north_m, east_m, fitness_values : array_like
        The readings the fit was made on.
    scan_radius_m, target_radius_m : float
        The scan radius and the target radius the fit assumed, metres.
    fit : CentreFit
        The fit with the assumed radius.
    fitness_noise_floor : float
        Least residual standard deviation assumed.
    """
    pn = np.asarray(north_m, dtype=np.float64)
    pe = np.asarray(east_m, dtype=np.float64)
    f = np.asarray(fitness_values, dtype=np.float64)

    def residuals(x: NDArray[np.float64]) -> NDArray[np.float64]:
        d = np.hypot(pn - x[0], pe - x[1])
        return fitness(d, scan_radius_m, float(x[2])) - f

    start = np.array([fit.north_m, fit.east_m, target_radius_m])
    free = least_squares(
        residuals,
        start,
        x_scale=100.0,
        bounds=([-np.inf, -np.inf, 1.0], [np.inf, np.inf, np.inf]),
    )
    rss_assumed = float(np.sum(residuals(start) ** 2))
    rss_free = float(np.sum(np.asarray(free.fun) ** 2))
    dof = max(int(np.count_nonzero(f > 0.0)) - 3, 1)
    variance = max(rss_free / dof, fitness_noise_floor**2)
    return RadiusCheck(
        misfit_f=max(rss_assumed - rss_free, 0.0) / variance,
        north_m=float(free.x[0]),
        east_m=float(free.x[1]),
        radius_m=float(free.x[2]),
    )


def fitness_slope_per_m(
    distance_m: NDArray[np.float64], scan_radius_m: float, target_radius_m: float
) -> NDArray[np.float64]:
    """Derivative of ``geometry.circles.fitness`` with respect to the distance, per metre.

    Moving the circles apart by dd changes the lens area by minus its chord length times
    dd, so the slope is ``-chord / (pi * target_radius**2)`` where the circles cross and
    0 where one holds the other or they are apart.
    """
    d = np.asarray(distance_m, dtype=np.float64)
    ra, rb = scan_radius_m, target_radius_m
    k = (-d + ra + rb) * (d + ra - rb) * (d - ra + rb) * (d + ra + rb)
    crossing = (d > abs(ra - rb)) & (d < ra + rb)
    chord_m = np.where(crossing, np.sqrt(np.maximum(k, 0.0)) / np.maximum(d, 1e-9), 0.0)
    return np.asarray(-chord_m / (np.pi * rb * rb))


def max_fitness_slope_per_m(scan_radius_m: float, target_radius_m: float) -> float:
    """Largest change of ``geometry.circles.fitness`` per metre of distance, per metre.

    The chord of the lens is at most the smaller diameter (:func:`fitness_slope_per_m`),
    so two readings ``d`` metres apart differ by at most ``d`` times this.
    """
    return 2.0 * min(scan_radius_m, target_radius_m) / (math.pi * target_radius_m**2)


def distance_for_fitness_m(
    fitness_value: float, scan_radius_m: float, target_radius_m: float
) -> float:
    """The distance between the centres at which the sensor reads a fitness, metres.

    The inverse of ``geometry.circles.fitness`` on its decreasing stretch: 0 for the
    fitness at coincident centres (1 for equal radii) or more, the detection range
    (scan plus target radius) for 0 or less. Found by bisection to a millimetre.
    """
    low_m, high_m = 0.0, scan_radius_m + target_radius_m
    if fitness_value <= 0.0:
        return high_m
    if fitness_value >= float(fitness(0.0, scan_radius_m, target_radius_m)):
        return low_m
    while high_m - low_m > 1e-3:
        mid_m = 0.5 * (low_m + high_m)
        if float(fitness(mid_m, scan_radius_m, target_radius_m)) > fitness_value:
            low_m = mid_m
        else:
            high_m = mid_m
    return 0.5 * (low_m + high_m)


def _jacobian(
    c: NDArray[np.float64],
    pn: NDArray[np.float64],
    pe: NDArray[np.float64],
    scan_radius_m: float,
    target_radius_m: float,
) -> NDArray[np.float64]:
    """Derivative of each reading's predicted fitness with respect to the centre."""
    dn, de = c[0] - pn, c[1] - pe
    d = np.maximum(np.hypot(dn, de), 1e-9)
    slope = fitness_slope_per_m(d, scan_radius_m, target_radius_m)
    return np.column_stack([slope * dn / d, slope * de / d])


def _worst_sigma_m(jacobian: NDArray[np.float64], variance: float) -> float:
    information = jacobian.T @ jacobian
    eigenvalues = np.linalg.eigvalsh(information)
    # A near-zero eigenvalue means a direction the readings do not constrain.
    if eigenvalues[0] <= 1e-12 * max(float(eigenvalues[-1]), 1e-300):
        return math.inf
    return math.sqrt(variance / float(eigenvalues[0]))


def max_bearing_gap_rad(
    centre_north_m: float, centre_east_m: float, north_m: ArrayLike, east_m: ArrayLike
) -> float:
    """Largest angular gap between the bearings from a centre to a set of points, radians.

    Below pi the centre lies strictly inside the points' convex hull; 2 pi for one point.
    """
    bearings = np.sort(
        np.arctan2(
            np.asarray(east_m, dtype=np.float64) - centre_east_m,
            np.asarray(north_m, dtype=np.float64) - centre_north_m,
        )
    )
    if bearings.size == 0:
        return 2.0 * math.pi
    gaps = np.diff(np.append(bearings, bearings[0] + 2.0 * math.pi))
    return float(gaps.max())


def abeam_points(
    point_north_m: float,
    point_east_m: float,
    distance_m: float,
    north_m: ArrayLike,
    east_m: ArrayLike,
) -> list[tuple[float, float]]:
    """The two points `distance_m` either side of a point, across the principal line of a set.

    Along a straight pass the best reading is the closest approach, so the target's
    centre lies abeam of it at the distance its fitness gives: the two candidates to
    start a fit from (a start on the pass itself sits on the ridge between them).
    """
    pts = np.column_stack(
        [np.asarray(north_m, dtype=np.float64), np.asarray(east_m, dtype=np.float64)]
    )
    direction = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)[2][0]
    normal = np.array([-direction[1], direction[0]]) * distance_m
    return [
        (point_north_m + float(normal[0]), point_east_m + float(normal[1])),
        (point_north_m - float(normal[0]), point_east_m - float(normal[1])),
    ]


def principal_mirror(
    point_north_m: float, point_east_m: float, north_m: ArrayLike, east_m: ArrayLike
) -> tuple[float, float]:
    """Mirror image of a point across the principal line (least-squares line) of a point set.

    A target seen along one straight pass fits equally well on either side of it; the
    mirror of the current estimate is the other candidate worth starting a fit from.
    """
    pts = np.column_stack(
        [np.asarray(north_m, dtype=np.float64), np.asarray(east_m, dtype=np.float64)]
    )
    mean = pts.mean(axis=0)
    # The principal direction is the leading right-singular vector of the centred points.
    direction = np.linalg.svd(pts - mean, full_matrices=False)[2][0]
    offset = np.array([point_north_m, point_east_m]) - mean
    along = float(offset @ direction) * direction
    mirrored = mean + 2.0 * along - offset
    return float(mirrored[0]), float(mirrored[1])
