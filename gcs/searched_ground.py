"""The searched ground as the operator sees it, by mission time.

The same raster law as the search's coverage (:class:`gcs.search.coverage.CellRaster`:
a cell is searched once its centre lies within a reading's scan circle), at
the search's resolution (a fifth of the scan radius), holding the mission
time each cell was first searched: the view draws it at any moment of a live
run or a replay, and ``paths.png`` draws it at the end.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gcs.search.coverage import CellRaster
from protocol.mission_file import Area

#: Cells per scan radius, as the search's coverage raster.
CELLS_PER_SCAN_RADIUS = 5


class SearchedGround:
    """Per raster cell, the mission time it was first within a reading's scan circle.

    Parameters
    ----------
    area : Area
        The search area.
    scan_radius_m : float
        The scan circle's radius, metres: cells are a fifth of it (at most
        ``max_cells`` per axis).
    """

    def __init__(self, area: Area, scan_radius_m: float, max_cells: int = 160) -> None:
        self.area = area
        cell_m = scan_radius_m / CELLS_PER_SCAN_RADIUS
        n_north = min(max_cells, max(1, math.ceil((area.north_m[1] - area.north_m[0]) / cell_m)))
        n_east = min(max_cells, max(1, math.ceil((area.east_m[1] - area.east_m[0]) / cell_m)))
        self._raster = CellRaster(area, n_north, n_east)
        self._cell_m = (
            (area.north_m[1] - area.north_m[0]) / n_north,
            (area.east_m[1] - area.east_m[0]) / n_east,
        )
        self.first_s: NDArray[np.float64] = np.full((n_north, n_east), np.inf)

    def mark(self, time_s: float, north_m: float, east_m: float, radius_m: float) -> None:
        """A reading at mission time ``time_s``: its scan circle is searched."""
        self._raster.add_disk(north_m, east_m, radius_m)
        # Only the disk's window can change (a reading a second per vehicle at 5 Hz).
        rows, cols = self.first_s.shape
        (north_lo, _), (east_lo, _) = self.area.north_m, self.area.east_m
        i0 = max(0, math.floor((north_m - radius_m - north_lo) / self._cell_m[0]))
        i1 = min(rows, math.ceil((north_m + radius_m - north_lo) / self._cell_m[0]) + 1)
        j0 = max(0, math.floor((east_m - radius_m - east_lo) / self._cell_m[1]))
        j1 = min(cols, math.ceil((east_m + radius_m - east_lo) / self._cell_m[1]) + 1)
        if i0 >= i1 or j0 >= j1:
            return
        window = self.first_s[i0:i1, j0:j1]
        window[(self._raster.counts[i0:i1, j0:j1] > 0) & np.isinf(window)] = time_s

    def to_json(self) -> dict[str, Any]:
        """Rows from the area's south edge, columns from its west edge; None: never searched."""
        rows, cols = self.first_s.shape
        return {
            "north_m": list(self.area.north_m),
            "east_m": list(self.area.east_m),
            "rows": rows,
            "cols": cols,
            "first_s": [None if math.isinf(t) else round(float(t), 1) for t in self.first_s.flat],
        }

    def searched(self, t_s: float = math.inf) -> NDArray[np.bool_]:
        """Cells searched by mission time ``t_s``; rows from the south edge."""
        return np.asarray(np.isfinite(self.first_s) & (self.first_s <= t_s))
