"""Each vehicle's territory: the search area shared out in equal parts from the starts.

The `adaptive` pattern gives every searching vehicle a territory when the search
starts. A teammate's ground counts, in a vehicle's fitness, as searched when its owner
could be there, so that a vehicle takes a teammate's ground only where it is much
sooner, and the swarm spreads out instead of crowding where it entered (see
:mod:`gcs.search.adaptive`).

The share is an additively weighted Voronoi diagram of the starts: a cell belongs to
the start that minimises its distance to the cell plus an offset of that start's own.
The offsets are found so that every territory holds the same number of cells: each
round sets every offset to the value that would give its territory its share with the
others held, and moves it :data:`DAMPING` of the way there (moving all of them the whole
way overshoots: neighbours' boundaries swing back and forth). Vehicles that start
abreast, as a swarm does, get territories that fan out from the line they start on.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Rounds of the offsets, at most; they stop once every territory is within
#: :data:`TOLERANCE` of its share.
ROUNDS = 400
TOLERANCE = 0.01
DAMPING = 0.8
#: Over more cells than MANY_CELLS the offsets are first found for a fixed random draw of
#: DRAWN_CELLS of them, then refined on all: wide-16's sixteen vehicles on an 8 km square
#: (25 600 cells) take about 270 rounds on the draw and 20 on all the cells, 2.1 s
#: against 8.0 s for all the rounds on all the cells.
MANY_CELLS = 15000
DRAWN_CELLS = 4000


def territories(cells_ne: NDArray[np.float64], starts_ne: NDArray[np.float64]) -> NDArray[np.intp]:
    """The index of the start whose territory each cell is in, territories equal in size.

    Parameters
    ----------
    cells_ne : ndarray, shape (n, 2)
        The cells' centres (north, east), metres.
    starts_ne : ndarray, shape (k, 2)
        Where the vehicles start (north, east), metres.

    Returns
    -------
    ndarray of int, shape (n,)
        Per cell, the row of `starts_ne` that owns it. Each territory holds n / k cells
        within :data:`TOLERANCE` (for starts in general position and n much larger than
        k).
    """
    distance_m = _distances_m(cells_ne, starts_ne)
    cells, count = distance_m.shape
    if count == 1 or cells < 2 * count:
        return np.argmin(distance_m, axis=1)
    offset_m = np.zeros(count)
    if cells > MANY_CELLS:
        # A fixed draw, so that the share is a function of its inputs.
        drawn = np.random.default_rng(0).choice(cells, DRAWN_CELLS, replace=False)
        offset_m = _balanced_offsets_m(distance_m[drawn], offset_m)
    offset_m = _balanced_offsets_m(distance_m, offset_m)
    return np.argmin(distance_m + offset_m, axis=1)


def _balanced_offsets_m(
    distance_m: NDArray[np.float64], offset_m: NDArray[np.float64]
) -> NDArray[np.float64]:
    # The offsets, from these, that give every start an equal share of the cells
    # (distance_m: cells down, starts across).
    cells, count = distance_m.shape
    share = cells // count
    rows = np.arange(cells)
    offset_m = offset_m.copy()
    for _ in range(ROUNDS):
        total_m = distance_m + offset_m
        nearest = np.argpartition(total_m, 1, axis=1)
        first, second = nearest[:, 0], nearest[:, 1]
        counts = np.bincount(first, minlength=count)
        if np.max(np.abs(counts - share)) <= TOLERANCE * share:
            break
        wanted_m = np.empty(count)
        for i in range(count):
            # Cell c is in territory i while offset_i < margin_c: its least offset
            # distance to another start, less its distance to this one.
            others_m = np.where(first == i, total_m[rows, second], total_m[rows, first])
            margin_m = np.partition(others_m - distance_m[:, i], [cells - share - 1, cells - share])
            wanted_m[i] = 0.5 * (margin_m[cells - share - 1] + margin_m[cells - share])
        offset_m += DAMPING * (wanted_m - offset_m)
    return offset_m


def _distances_m(
    cells_ne: NDArray[np.float64], starts_ne: NDArray[np.float64]
) -> NDArray[np.float64]:
    # Cells down, starts across.
    return np.hypot(
        cells_ne[:, None, 0] - starts_ne[None, :, 0], cells_ne[:, None, 1] - starts_ne[None, :, 1]
    )
