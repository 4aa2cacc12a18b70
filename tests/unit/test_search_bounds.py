"""The entry-point coverage bound (gcs.search.bounds): exact areas and the bound's laws."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.fleet_view import SensorReading
from gcs.launcher import fly_lockstep
from gcs.search.bounds import CoverageBound, mission_bound, reachable_area_m2
from gcs.search.config import STRATEGIES, TRIM_SPEED_MPS
from gcs.searched_ground import SearchedGround
from protocol.mission_file import Area, load_mission, load_plan

ROOT = Path(__file__).resolve().parents[2]
SQUARE = Area((0.0, 4000.0), (0.0, 4000.0))


def _grid_area_m2(area: Area, starts: list[tuple[float, float]], radius_m: float) -> float:
    # Midpoint rule on a 1000 x 1000 grid: an independent check of the exact integral.
    n = 1000
    north = area.north_m[0] + (np.arange(n) + 0.5) * area.size_north_m / n
    east = area.east_m[0] + (np.arange(n) + 0.5) * area.size_east_m / n
    nn, ee = np.meshgrid(north, east, indexing="ij")
    inside = np.zeros_like(nn, dtype=bool)
    for s_n, s_e in starts:
        inside |= (nn - s_n) ** 2 + (ee - s_e) ** 2 <= radius_m**2
    return float(inside.mean()) * area.area_m2


def test_reachable_area_is_a_quarter_disc_from_a_corner_and_a_disc_inside() -> None:
    assert reachable_area_m2(SQUARE, [(0.0, 0.0)], 1500.0) == pytest.approx(math.pi * 1500.0**2 / 4)
    assert reachable_area_m2(SQUARE, [(2000.0, 2000.0)], 800.0) == pytest.approx(math.pi * 800.0**2)
    assert reachable_area_m2(SQUARE, [(2000.0, 2000.0)], 5000.0) == pytest.approx(16e6)
    assert reachable_area_m2(SQUARE, [(-300.0, -300.0)], 400.0) == 0.0


@pytest.mark.parametrize(
    ("starts", "radius_m"),
    [
        ([(-300.0, -300.0)], 2500.0),
        ([(-300.0, -300.0), (-300.0, 100.0), (-300.0, 500.0), (-300.0, 900.0)], 700.0),
        ([(-300.0, -300.0), (-300.0, 100.0), (-300.0, 500.0), (-300.0, 900.0)], 3100.0),
        ([(1000.0, 3900.0), (1000.0, 5000.0)], 1700.0),
        ([(4500.0, -2000.0), (4500.0, 6000.0)], 2600.0),
    ],
)
def test_reachable_area_matches_a_fine_grid_integration(
    starts: list[tuple[float, float]], radius_m: float
) -> None:
    # The grid's error is the cells the circles' boundary crosses: about their length
    # times a cell (4 m) / 2, under 0.1 % of the area here.
    assert reachable_area_m2(SQUARE, starts, radius_m) == pytest.approx(
        _grid_area_m2(SQUARE, starts, radius_m), abs=0.001 * SQUARE.area_m2
    )


def test_bound_of_a_square_entered_at_a_corner_matches_the_hand_computation() -> None:
    # One vehicle from the corner (0, 0) of a 4 km square, W = 1000 m, v = 40 m/s. The
    # reach is the quarter disc pi r^2 / 4 (r = v tau + W/2 <= 4000 m), so the bracket
    # pi r^2 / 4 - N W v tau falls while r < r* = 2 N W / pi = 636.6 m and rises after.
    # Up to r*, the reach decides: F = pi (v t + W/2)^2 / (4 A). Past it, tau at r*:
    # F A = N^2 W^2 / pi + N W v t - N W (2 N W / pi - W/2) = N W v t + N W^2 / 2 - N^2 W^2 / pi.
    bound = CoverageBound(SQUARE, ((0.0, 0.0),), 1, 40.0, 1000.0, step_s=0.01)
    a = 16e6
    assert bound.fraction([0.0])[0] == pytest.approx(math.pi * 500.0**2 / 4 / a)
    assert bound.fraction([2.0])[0] == pytest.approx(math.pi * 580.0**2 / 4 / a)
    for t_s in (5.0, 50.0):
        hand = (1000.0 * 40.0 * t_s + 1000.0**2 / 2 - 1000.0**2 / math.pi) / a
        assert bound.fraction([t_s])[0] == pytest.approx(hand, rel=1e-6)
    # The median: F = 1/2 on the linear part, t = (A/2 - W^2/2 + W^2/pi) / (W v).
    median_s = (a / 2 - 1000.0**2 / 2 + 1000.0**2 / math.pi) / (1000.0 * 40.0)
    assert bound.time_to_fraction_s(0.5) == pytest.approx(median_s, abs=0.01)


def test_bound_of_the_paper_set_up_from_the_entry_alone_is_the_issue_figure() -> None:
    # Four vehicles all at the entry 300 m outside the corner: 0.79 T* and 1.19 T*.
    bound = CoverageBound(SQUARE, ((-300.0, -300.0),), 4, TRIM_SPEED_MPS, 1000.0)
    assert bound.time_to_fraction_s(0.5) / bound.t_star_s == pytest.approx(0.790, abs=0.001)
    assert bound.time_to_fraction_s(0.9) / bound.t_star_s == pytest.approx(1.190, abs=0.001)


def test_mission_bound_starts_the_vehicles_where_the_simulator_does() -> None:
    plan = load_plan(ROOT / "missions" / "paper-random.yaml")
    bound = mission_bound(plan, TRIM_SPEED_MPS)
    assert bound.starts_ne == ((-300.0, -300.0), (-300.0, 100.0), (-300.0, 500.0), (-300.0, 900.0))
    assert bound.sweep_width_m == 1000.0
    assert bound.t_star_s == pytest.approx(16e6 / (4 * 1000.0 * TRIM_SPEED_MPS))
    # Spread 1.2 km along the south edge, they reach more ground sooner than from the
    # entry alone: 0.62 T* and 1.02 T*.
    assert bound.time_to_fraction_s(0.5) / bound.t_star_s == pytest.approx(0.622, abs=0.001)
    assert bound.time_to_fraction_s(0.9) / bound.t_star_s == pytest.approx(1.022, abs=0.001)


@st.composite
def bounds(draw: st.DrawFn) -> CoverageBound:
    north0 = draw(st.floats(-5000.0, 5000.0))
    east0 = draw(st.floats(-5000.0, 5000.0))
    area = Area(
        (north0, north0 + draw(st.floats(200.0, 8000.0))),
        (east0, east0 + draw(st.floats(200.0, 8000.0))),
    )
    n = draw(st.integers(1, 6))
    start_north = draw(st.floats(-7000.0, 7000.0))
    start_east = draw(st.floats(-7000.0, 7000.0))
    spacing = draw(st.floats(0.0, 800.0))
    bound = CoverageBound(
        area=area,
        starts_ne=tuple((start_north, start_east + i * spacing) for i in range(n)),
        vehicles=n,
        speed_mps=draw(st.floats(5.0, 60.0)),
        sweep_width_m=draw(st.floats(50.0, 1500.0)),
    )
    # A coarse tau grid (the laws hold for any step) keeps an example to ~150 areas.
    return replace(bound, step_s=max(1.0, bound.reach_limited_s() / 150))


@settings(max_examples=60, deadline=None)
@given(bound=bounds(), data=st.data())
def test_bound_is_a_fraction_growing_with_time_below_reach_and_sweep(
    bound: CoverageBound, data: st.DataObject
) -> None:
    horizon_s = 1.2 * (bound.reach_limited_s() + bound.t_star_s)
    t_s = np.sort(data.draw(st.lists(st.floats(0.0, horizon_s), min_size=2, max_size=12)))
    f = bound.fraction(t_s)
    assert np.all((f >= 0.0) & (f <= 1.0))
    assert np.all(np.diff(f) >= -1e-12)
    a = bound.area.area_m2
    at_start = reachable_area_m2(bound.area, bound.starts_ne, 0.5 * bound.sweep_width_m) / a
    for t, value in zip(t_s, f, strict=True):
        # tau = 0: the perfect sweep from what the starts see; tau = t: the reach.
        assert value <= min(1.0, at_start + t / bound.t_star_s) + 1e-9
        reach = bound.speed_mps * t + 0.5 * bound.sweep_width_m
        assert value <= reachable_area_m2(bound.area, bound.starts_ne, reach) / a + 1e-9
    # Once in reach of everything and given T* more, any tau leaves the whole area.
    assert bound.fraction([bound.reach_limited_s() + bound.t_star_s])[0] == pytest.approx(1.0)


@settings(max_examples=40, deadline=None)
@given(bound=bounds(), fraction=st.floats(0.05, 1.0))
def test_time_to_fraction_is_where_the_bound_reaches_it(
    bound: CoverageBound, fraction: float
) -> None:
    t_s = bound.time_to_fraction_s(fraction)
    assert bound.fraction([t_s])[0] >= fraction
    if t_s > 0.01:
        assert bound.fraction([t_s - 0.01])[0] < fraction


@settings(max_examples=60, deadline=None)
@given(bound=bounds(), r1=st.floats(0.0, 12000.0), r2=st.floats(0.0, 12000.0))
def test_reachable_area_grows_with_the_radius_up_to_the_area(
    bound: CoverageBound, r1: float, r2: float
) -> None:
    low, high = sorted((r1, r2))
    u_low = reachable_area_m2(bound.area, bound.starts_ne, low)
    u_high = reachable_area_m2(bound.area, bound.starts_ne, high)
    assert 0.0 <= u_low <= u_high + 1e-6 * bound.area.area_m2
    assert u_high <= bound.area.area_m2
    # No more than the discs' total area, no less than the biggest one's share.
    assert u_high <= len(bound.starts_ne) * math.pi * high**2 + 1e-6
    assert (
        u_high
        >= max(reachable_area_m2(bound.area, [s], high) for s in bound.starts_ne)
        - 1e-6 * bound.area.area_m2
    )


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_no_strategy_covers_more_than_the_bound_allows(strategy: str) -> None:
    # The paper's fleet from its entry over a 2.4 km square, for two minutes: the bound
    # limits by reach up to about 80 s there and by the sweep rate after.
    mission = load_mission(ROOT / "missions" / "paper-random.yaml")
    mission = replace(
        mission,
        area=Area((0.0, 2400.0), (0.0, 2400.0)),
        search=replace(mission.search, strategy=strategy, time_limit_s=120.0),
    )
    detection_range_m = mission.search.scan_radius_m + mission.search.target_radius_m
    bound = mission_bound(mission, TRIM_SPEED_MPS)
    for seed in (1, 2):
        ground = SearchedGround(mission.area, mission.search.scan_radius_m)
        times: list[float] = []

        def mark(
            t_s: float, event: object, ground: SearchedGround = ground, times: list[float] = times
        ) -> None:
            if isinstance(event, SensorReading):
                ground.mark(event.time_s, event.north_m, event.east_m, detection_range_m)
                times.append(event.time_s)

        fly_lockstep(mission, seed=seed, on_event=mark)
        # A cell counts once its centre is within W/2 of a reading, so all of it lies
        # within W/2 + d of the track, d the cell's half diagonal: the counted ground is
        # at most what the bound allows a sweep width W + 2 d. That is the raster's whole
        # tolerance (d = 35 m here, against W = 1000 m).
        rows, cols = ground.first_s.shape
        half_diagonal_m = 0.5 * math.hypot(2400.0 / rows, 2400.0 / cols)
        widened = replace(bound, sweep_width_m=bound.sweep_width_m + 2.0 * half_diagonal_m)
        t_s = np.unique(times)
        searched = np.array([ground.searched(t).mean() for t in t_s])
        assert times and searched[-1] > 0.5
        assert np.all(searched <= widened.fraction(t_s)), strategy
