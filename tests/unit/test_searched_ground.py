"""The view's searched ground follows the search's coverage law, and keeps when each cell
was first searched."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.search.chromosome import ChromosomeGrid
from gcs.search.coverage import Coverage
from gcs.searched_ground import SearchedGround
from protocol.mission_file import Area

AREA = Area(north_m=(0.0, 4000.0), east_m=(-1000.0, 3000.0))
SCAN_RADIUS_M = 250.0

readings = st.lists(
    st.tuples(
        st.floats(-600.0, 4600.0, allow_nan=False), st.floats(-1600.0, 3600.0, allow_nan=False)
    ),
    max_size=40,
)


@settings(max_examples=60, deadline=None)
@given(readings)
def test_searched_ground_covers_what_the_search_counts_as_covered(
    points: list[tuple[float, float]],
) -> None:
    coverage = Coverage(ChromosomeGrid(AREA, 4), SCAN_RADIUS_M, taboo_radius_m=200.0)
    ground = SearchedGround(AREA, SCAN_RADIUS_M)
    for i, (north_m, east_m) in enumerate(points):
        coverage.mark_scan(north_m, east_m)
        ground.mark(float(i), north_m, east_m, SCAN_RADIUS_M)
    assert ground.searched().mean() == coverage.fraction()


@settings(max_examples=60, deadline=None)
@given(readings)
def test_each_cell_keeps_the_time_it_was_first_searched(
    points: list[tuple[float, float]],
) -> None:
    ground = SearchedGround(AREA, SCAN_RADIUS_M)
    for i, (north_m, east_m) in enumerate(points):
        ground.mark(float(i), north_m, east_m, SCAN_RADIUS_M)
        # By time i exactly the first i + 1 readings count; before it one fewer.
        once = SearchedGround(AREA, SCAN_RADIUS_M)
        for n, e in points[: i + 1]:
            once.mark(0.0, n, e, SCAN_RADIUS_M)
        assert np.array_equal(ground.searched(float(i)), once.searched())
