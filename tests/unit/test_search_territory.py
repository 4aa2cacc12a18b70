"""The territories the `adaptive` search shares the area out in (gcs.search.territory)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.search import territory
from gcs.search.territory import TOLERANCE, territories

CELL_M = 50.0


def cells(north_m: float, east_m: float) -> np.ndarray:
    """The centres of the 50 m cells of a rectangle from the origin, rows (north, east)."""
    north, east = np.meshgrid(
        np.arange(CELL_M / 2, north_m, CELL_M), np.arange(CELL_M / 2, east_m, CELL_M)
    )
    return np.stack([north.ravel(), east.ravel()], axis=1)


STARTS = st.lists(
    st.tuples(st.floats(-1000.0, 3000.0), st.floats(-1000.0, 3000.0)),
    min_size=2,
    max_size=6,
).filter(
    lambda points: (
        min(np.hypot(a[0] - b[0], a[1] - b[1]) for i, a in enumerate(points) for b in points[:i])
        >= 100.0
    )
)


@settings(max_examples=40, deadline=None)
@given(STARTS)
def test_every_territory_holds_an_equal_share_of_the_cells(
    starts: list[tuple[float, float]],
) -> None:
    grid = cells(2000.0, 2000.0)
    # Each start nudged off the grid's mirror lines: starts mirrored across one have a
    # row of cells exactly equally near both, which no offset can split.
    nudged = np.array(starts) + np.outer(np.arange(len(starts)), [0.37, 0.61])
    owner = territories(grid, nudged)
    counts = np.bincount(owner, minlength=len(starts))
    share = grid.shape[0] / len(starts)
    assert np.all(np.abs(counts - share) <= TOLERANCE * share + 1.0)


def test_two_starts_mirrored_across_the_area_split_it_at_the_middle() -> None:
    grid = cells(1000.0, 4000.0)
    owner = territories(grid, np.array([[500.0, -300.0], [500.0, 4300.0]]))
    assert np.array_equal(owner, (grid[:, 1] > 2000.0).astype(int))


def test_vehicles_abreast_get_territories_side_by_side_in_their_order() -> None:
    # Four vehicles 400 m apart south of a 6 km x 2 km strip, as a swarm enters: each
    # gets a quarter, west to east in the order they start.
    grid = cells(2000.0, 6000.0)
    starts = np.array([[-300.0, 2400.0 + 400.0 * k] for k in range(4)])
    owner = territories(grid, starts)
    mean_east_m = [grid[owner == k, 1].mean() for k in range(4)]
    assert mean_east_m == sorted(mean_east_m)
    assert np.all(np.abs(np.bincount(owner) - grid.shape[0] / 4) <= TOLERANCE * grid.shape[0] / 4)
    # The outer ones reach the strip's ends.
    assert owner[np.argmin(grid[:, 1])] == 0 and owner[np.argmax(grid[:, 1])] == 3


def test_a_single_vehicle_owns_everything() -> None:
    grid = cells(1000.0, 1000.0)
    assert np.all(territories(grid, np.array([[5000.0, 5000.0]])) == 0)


def test_the_share_found_first_on_a_draw_of_many_cells_is_as_even(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # As on wide-16's 25 600 cells, on a smaller grid: offsets found on a draw of the
    # cells, then refined on all of them.
    monkeypatch.setattr(territory, "MANY_CELLS", 1000)
    monkeypatch.setattr(territory, "DRAWN_CELLS", 400)
    grid = cells(2000.0, 2000.0)
    starts = np.array([[-300.0 - 100.0 * k, -300.0 + 300.0 * k] for k in range(8)])
    counts = np.bincount(territory.territories(grid, starts), minlength=8)
    share = grid.shape[0] / 8
    assert np.all(np.abs(counts - share) <= TOLERANCE * share + 1.0)
