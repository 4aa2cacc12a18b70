"""Searched area, coverage and the paper's taboo list: rejection, release, exhaustion."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.search.chromosome import ChromosomeGrid
from gcs.search.coverage import CellRaster, Coverage, TabooList
from gcs.search.paper import TabooEvolutionarySearch
from protocol.mission_file import Area

AREA = Area(north_m=(0.0, 4000.0), east_m=(0.0, 4000.0))
GRID = ChromosomeGrid(AREA, 4)


def paper_search(seed: int) -> tuple[TabooEvolutionarySearch, TabooList, Coverage]:
    coverage = Coverage(GRID, scan_radius_m=250.0, taboo_radius_m=200.0)
    taboo = TabooList(GRID, coverage, taboo_radius_m=200.0)
    return TabooEvolutionarySearch(GRID, taboo, np.random.default_rng(seed)), taboo, coverage


def test_disk_marks_exactly_the_cell_centres_within_the_radius_edge_included() -> None:
    raster = CellRaster(Area((0.0, 10.0), (0.0, 10.0)), 10, 10)
    raster.add_disk(4.5, 4.5, 2.0)
    centres = np.arange(10) + 0.5
    expected = np.hypot(centres[:, None] - 4.5, centres[None, :] - 4.5) <= 2.0
    assert (raster.marked() == expected).all()
    assert raster.marked()[4, 6]  # exactly 2.0 away


def test_disk_outside_the_area_marks_nothing_and_negative_delta_undoes() -> None:
    raster = CellRaster(AREA, 16, 16)
    raster.add_disk(-1000.0, -1000.0, 200.0)
    assert not raster.marked().any()
    raster.add_disk(125.0, 125.0, 200.0)
    raster.add_disk(125.0, 125.0, 200.0, delta=-1)
    assert not raster.marked().any()


@settings(max_examples=30, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.lists(st.tuples(st.floats(-500, 4500), st.floats(-500, 4500)), max_size=60),
)
def test_taboo_never_returns_a_point_near_a_generated_or_searched_point(
    seed: int, readings: list[tuple[float, float]]
) -> None:
    search, _, coverage = paper_search(seed)
    for north_m, east_m in readings:
        coverage.mark_scan(north_m, east_m)
    generated: list[tuple[float, float]] = []
    for _ in range(40):
        point = search.next_point(1, 0.0, 0.0)
        if point is None:
            break
        assert all(math.dist(point, g) > 200.0 for g in generated)
        assert all(math.dist(point, r) > 200.0 for r in readings)
        generated.append(point)


def test_a_track_flown_through_the_area_rejects_the_grid_points_beside_it() -> None:
    search, taboo, coverage = paper_search(1)
    # A vehicle flew the diagonal, reading every 8.4 m (5 Hz at 42 m/s).
    for s in np.arange(0.0, 4000.0, 8.4):
        coverage.mark_scan(float(s), float(s))
    diagonal = [c for c in range(256) if c >> 4 == c & 15]
    assert all(taboo.is_tabooed(c) for c in diagonal)
    for _ in range(50):
        point = search.next_point(1, 0.0, 0.0)
        assert point is not None
        assert abs(point[0] - point[1]) / math.sqrt(2.0) > 200.0
    # Rejected candidates were regenerated, not accepted.
    assert search.rejections > 0


def test_exhaustion_every_grid_point_once_then_none() -> None:
    search, taboo, _ = paper_search(5)
    points = [search.next_point(v % 4, 0.0, 0.0) for v in range(256)]
    # With the taboo radius (200 m) below the grid spacing (250 m) each grid point is
    # generated exactly once before the area counts as fully searched.
    assert len(set(points)) == 256
    assert taboo.exhausted() and search.exhausted()
    assert search.next_point(1, 0.0, 0.0) is None


def test_released_points_can_be_generated_again() -> None:
    search, _, _ = paper_search(2)
    points = [search.next_point(1, 0.0, 0.0) for _ in range(256)]
    assert search.exhausted()
    lost = [p for p in points[-3:] if p is not None]
    search.release(1, lost, None)
    assert not search.exhausted()
    again = {search.next_point(2, 0.0, 0.0) for _ in range(3)}
    assert again == set(lost)


def test_coverage_fraction_counts_the_scanned_area() -> None:
    coverage = Coverage(GRID, scan_radius_m=250.0, taboo_radius_m=200.0)
    assert coverage.fraction() == 0.0
    coverage.mark_scan(2000.0, 2000.0)
    disk = math.pi * 250.0**2 / 4000.0**2
    assert abs(coverage.fraction() - disk) < 0.1 * disk
    # Scan circles 300 m apart on a square lattice leave no gaps (half diagonal 212 m).
    for north_m in np.arange(150.0, 4000.0, 300.0):
        for east_m in np.arange(150.0, 4000.0, 300.0):
            coverage.mark_scan(float(north_m), float(east_m))
    assert coverage.fraction() > 0.99
    assert coverage.searched_codes().all()


def test_coverage_is_complete_only_when_every_cell_is_scanned_or_given_up() -> None:
    small = ChromosomeGrid(Area((0.0, 1000.0), (0.0, 1000.0)), 1)
    coverage = Coverage(small, scan_radius_m=250.0, taboo_radius_m=200.0)
    # Four grid points 500 m apart: flying them all leaves ground unseen.
    for north_m, east_m in small.points():
        coverage.mark_scan(north_m, east_m)
    assert coverage.searched_codes().all() and not coverage.complete()
    # The nearest unseen cell, passing over ground a vehicle is already headed for.
    first = coverage.nearest_unsearched(0.0, 0.0)
    assert first is not None and first[0] < 100.0 and first[1] < 100.0
    second = coverage.nearest_unsearched(0.0, 0.0, claimed=[first])
    assert second is not None and math.dist(second, first) > 250.0
    # Scan a band along the edges and give up the middle, as out of reach.
    for along_m in np.arange(0.0, 1001.0, 50.0):
        for north_m, east_m in (
            (along_m, 0.0),
            (along_m, 1000.0),
            (0.0, along_m),
            (1000.0, along_m),
        ):
            coverage.mark_scan(north_m, east_m)
    assert not coverage.complete()
    coverage.mark_unreachable(500.0, 500.0, 360.0)
    assert coverage.complete() and coverage.nearest_unsearched(0.0, 0.0) is None
    # Ground given up settles the search but is not counted as seen.
    assert coverage.fraction() < 1.0


@settings(max_examples=30, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-500, 4500), st.floats(-500, 4500), st.booleans()),
        min_size=1,
        max_size=80,
    )
)
def test_complete_is_every_cell_centre_within_reach_of_a_scan_or_given_up(
    marks: list[tuple[float, float, bool]],
) -> None:
    coverage = Coverage(GRID, scan_radius_m=250.0, taboo_radius_m=200.0)
    # The raster's cells are 50 m: centres at 25, 75, ..., 3975 m.
    centres = np.arange(25.0, 4000.0, 50.0)
    north_c, east_c = np.meshgrid(centres, centres, indexing="ij")
    settled = np.zeros_like(north_c, dtype=bool)
    for north_m, east_m, given_up in marks:
        radius_m = 1500.0 if given_up else 250.0
        if given_up:
            coverage.mark_unreachable(north_m, east_m, radius_m)
        else:
            coverage.mark_scan(north_m, east_m)
        settled |= np.hypot(north_c - north_m, east_c - east_m) <= radius_m
        assert coverage.complete() == bool(settled.all())
        assert (coverage.nearest_unsearched(0.0, 0.0) is None) == bool(settled.all())
