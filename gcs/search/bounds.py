"""The entry-point coverage bound: how much of the area any search can have covered by t.

A target placed uniformly at random in the area is detected once a vehicle's track
passes within W / 2 of its centre, W = 2 (scan radius + target radius) being the sweep
width. The swarm starts at known points (the entry, vehicles spaced east of it) and flies
at most at speed v, so by time tau every point it can have covered lies within
``v tau + W / 2`` of a start; after tau, N vehicles add covered ground at most at
N W v square metres per second. Hence the fraction of the area that can be covered by t,
and so the probability that any search has detected the target by t, is at most::

    F(t) = min(1, min over 0 <= tau <= t of [ U(v tau + W/2) + N W v (t - tau) ] / A)

with ``U(r)`` the area of the search area within ``r`` of some start and A the area.
``tau = 0`` gives N W v t / A plus the ground within W / 2 of the starts (the perfect
sweep's ``t / T*`` where that is nothing), ``tau = t`` the ground within reach. The
median and the 90th percentile of the first detection of such a target are at least
the times at which F reaches 0.5 and 0.9.

``U`` is computed exactly (no sampling): the starts lie on one north line (the mission's
law, :meth:`protocol.mission_file.Swarm.start_ne`), so the ground within ``r`` of them on
the north line ``x`` is a union of east intervals of half-width
``h = sqrt(r^2 - (x - x0)^2)`` whose clipped length is piecewise linear in ``h``; between
the breakpoints it is integrated in closed form with the antiderivative of ``h``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from protocol.mission_file import Area, MissionPlan

Point = tuple[float, float]


def mission_bound(plan: MissionPlan, speed_mps: float) -> CoverageBound:
    """The bound of a mission: its area, its vehicles' starts (entry, spaced east),
    W = 2 (scan radius + target radius) and the given speed (m/s)."""
    swarm = plan.swarm
    return CoverageBound(
        area=plan.area,
        starts_ne=tuple(swarm.start_ne(i) for i in range(1, swarm.size + 1)),
        vehicles=swarm.size,
        speed_mps=speed_mps,
        sweep_width_m=2.0 * (plan.search.scan_radius_m + plan.search.target_radius_m),
    )


def _half_chord_integral(x_m: float, radius_m: float) -> float:
    """Antiderivative of ``sqrt(r^2 - x^2)`` at ``x`` (|x| <= r), square metres."""
    x_m = min(max(x_m, -radius_m), radius_m)
    return 0.5 * (
        x_m * math.sqrt(max(radius_m * radius_m - x_m * x_m, 0.0))
        + radius_m * radius_m * math.asin(x_m / radius_m)
    )


def _covered_length_m(
    centres_east_m: Sequence[float], half_width_m: float, east_m: tuple[float, float]
) -> float:
    """Length of ``east_m`` within ``half_width_m`` of some centre (sorted), metres."""
    total_m = 0.0
    reach_m = east_m[0]
    for centre_m in centres_east_m:
        low_m = max(centre_m - half_width_m, reach_m)
        high_m = min(centre_m + half_width_m, east_m[1])
        if high_m > low_m:
            total_m += high_m - low_m
            reach_m = high_m
    return total_m


def reachable_area_m2(area: Area, starts_ne: Sequence[Point], radius_m: float) -> float:
    """Area of the search area within ``radius_m`` of some start, exactly.

    Parameters
    ----------
    area : Area
        The search area (local frame, metres).
    starts_ne : sequence of (north_m, east_m)
        The start points; they must share one north coordinate (the swarm's entry line).
    radius_m : float
        The reach from each start, metres (>= 0).

    Returns
    -------
    float
        Square metres, between 0 and ``area.area_m2``.
    """
    if not starts_ne:
        raise ValueError("no start point")
    north0_m = starts_ne[0][0]
    if any(n != north0_m for n, _ in starts_ne):
        raise ValueError(f"start points must share one north coordinate, got {starts_ne}")
    if radius_m <= 0.0:
        return 0.0
    centres = sorted(e for _, e in starts_ne)
    # The covered length on a north line is piecewise linear in the half-chord h, with
    # breakpoints where an interval meets an edge or its neighbour's interval.
    kinks = {0.0, radius_m}
    for c in centres:
        kinks.update((abs(c - area.east_m[0]), abs(c - area.east_m[1])))
    kinks.update(0.5 * (b - a) for a, b in itertools.pairwise(centres))
    h_breaks = sorted(h for h in kinks if 0.0 <= h <= radius_m)
    # Each h breakpoint is met at x = x0 +- sqrt(r^2 - h^2) along north.
    x_lo, x_hi = area.north_m[0] - north0_m, area.north_m[1] - north0_m
    xs = {x_lo, x_hi}
    for h in h_breaks:
        d = math.sqrt(max(radius_m * radius_m - h * h, 0.0))
        xs.update((-d, d))
    grid = sorted(x for x in xs if max(x_lo, -radius_m) <= x <= min(x_hi, radius_m))
    total_m2 = 0.0
    for xa, xb in itertools.pairwise(grid):
        if xb <= xa:
            continue
        ha = math.sqrt(max(radius_m * radius_m - xa * xa, 0.0))
        hb = math.sqrt(max(radius_m * radius_m - xb * xb, 0.0))
        la = _covered_length_m(centres, ha, area.east_m)
        lb = _covered_length_m(centres, hb, area.east_m)
        if ha == hb:
            total_m2 += la * (xb - xa)
            continue
        # L(h) = a + b h on this piece (h is monotone in x between breakpoints).
        slope = (lb - la) / (hb - ha)
        offset = la - slope * ha
        total_m2 += offset * (xb - xa) + slope * (
            _half_chord_integral(xb, radius_m) - _half_chord_integral(xa, radius_m)
        )
    return min(max(total_m2, 0.0), area.area_m2)


@dataclass(frozen=True)
class CoverageBound:
    """The entry-point coverage bound of a mission (see the module docstring).

    Parameters
    ----------
    area : Area
        The search area.
    starts_ne : tuple of (north_m, east_m)
        Where the vehicles start, on one north line.
    vehicles : int
        N, the number of vehicles.
    speed_mps : float
        v, the vehicles' greatest ground speed, metres per second.
    sweep_width_m : float
        W, the width of ground a pass covers, metres: 2 (scan radius + target radius).
    step_s : float
        Resolution of the minimisation over tau, seconds. A coarser step only raises F
        (fewer candidates for the minimum), so the bound stays a bound.
    """

    area: Area
    starts_ne: tuple[Point, ...]
    vehicles: int
    speed_mps: float
    sweep_width_m: float
    step_s: float = 0.5

    def __post_init__(self) -> None:
        if self.vehicles < 1 or self.speed_mps <= 0.0 or self.sweep_width_m <= 0.0:
            raise ValueError(f"need N >= 1, v > 0 and W > 0, got {self}")

    @property
    def sweep_rate_m2ps(self) -> float:
        """N W v: the most ground the swarm can add per second, square metres."""
        return self.vehicles * self.sweep_width_m * self.speed_mps

    @property
    def t_star_s(self) -> float:
        """Koopman's T* = A / (N W v): the time to sweep the area once, seconds."""
        return self.area.area_m2 / self.sweep_rate_m2ps

    def reach_limited_s(self) -> float:
        """Time after which the reach no longer limits the bound (the farthest corner is
        within ``v t + W / 2`` of every start), seconds."""
        corners = [(n, e) for n in self.area.north_m for e in self.area.east_m]
        far_m = max(math.dist(s, c) for s in self.starts_ne for c in corners)
        return max(0.0, far_m - 0.5 * self.sweep_width_m) / self.speed_mps

    def fraction(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """F(t): the largest fraction of the area any search can have covered by each t.

        Parameters
        ----------
        t_s : array_like of float
            Times from the start, seconds (>= 0).

        Returns
        -------
        numpy.ndarray
            Fractions in [0, 1], the shape of ``t_s``.
        """
        times = np.asarray(t_s, dtype=np.float64)
        taus, best = self._least_slack
        rate = self.sweep_rate_m2ps
        # min over the grid's taus <= t, and tau = t itself (exact at the end point).
        index = np.clip(np.searchsorted(taus, times, side="right") - 1, 0, len(taus) - 1)
        at_t = np.array([self._slack_m2(float(t)) for t in times.flat]).reshape(times.shape)
        least = np.minimum(best[index], at_t)
        return np.asarray(np.clip((least + rate * times) / self.area.area_m2, 0.0, 1.0))

    def time_to_fraction_s(self, fraction: float) -> float:
        """The least t with F(t) >= ``fraction``: a lower bound on that quantile of the
        first detection of a uniformly placed target, seconds.

        Found by bisection on F (continuous and non-decreasing) to a millisecond.
        """
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"fraction must be in (0, 1], got {fraction}")
        low_s, high_s = 0.0, self.reach_limited_s() + self.t_star_s
        if float(self.fraction([0.0])[0]) >= fraction:
            return 0.0
        while high_s - low_s > 1e-3:
            mid_s = 0.5 * (low_s + high_s)
            if float(self.fraction([mid_s])[0]) >= fraction:
                high_s = mid_s
            else:
                low_s = mid_s
        return high_s

    @cached_property
    def _least_slack(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        # The running minimum over the tau grid of U(v tau + W/2) - N W v tau, up to the
        # time past which U is the whole area: a later tau <= t is beaten by tau = t
        # itself (the same U, less left to sweep), which fraction() always tries.
        taus = np.arange(0.0, self.reach_limited_s() + self.step_s, self.step_s)
        slack = np.array([self._slack_m2(float(tau)) for tau in taus])
        return taus, np.minimum.accumulate(slack)

    def _slack_m2(self, tau_s: float) -> float:
        """U(v tau + W/2) - N W v tau, square metres."""
        radius_m = self.speed_mps * tau_s + 0.5 * self.sweep_width_m
        return reachable_area_m2(self.area, self.starts_ne, radius_m) - self.sweep_rate_m2ps * tau_s
