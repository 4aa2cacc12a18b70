"""Bookkeeping of where the swarm has been: searched area, coverage and the taboo list.

All of it rests on :class:`CellRaster`, a regular raster of cell centres over the area
holding a count per cell; a disk adds to (or takes from) the cells whose centres it
contains. Counts rather than flags let a generated point's taboo be released again when
the vehicle that was to fly there is lost before reaching it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from gcs.search.chromosome import ChromosomeGrid
from geometry.compiled import kernel
from protocol.mission_file import Area


class RasterLayout(NamedTuple):
    """Where a raster's cells are: what compiled code over its counts needs (metres)."""

    north_centres_m: NDArray[np.float64]
    east_centres_m: NDArray[np.float64]
    north_lo_m: float
    east_lo_m: float
    cell_north_m: float
    cell_east_m: float


class CellRaster:
    """Counts over the centres of an ``n_north`` x ``n_east`` raster of an area.

    Parameters
    ----------
    area : Area
        The area; cell centres sit half a cell in from its edges.
    n_north, n_east : int
        Cells per axis.
    """

    def __init__(self, area: Area, n_north: int, n_east: int) -> None:
        self._north_lo_m, self._east_lo_m = area.north_m[0], area.east_m[0]
        self._cell_north_m = (area.north_m[1] - area.north_m[0]) / n_north
        self._cell_east_m = (area.east_m[1] - area.east_m[0]) / n_east
        self._north_m = self._centres_m(self._north_lo_m, self._cell_north_m, n_north)
        self._east_m = self._centres_m(self._east_lo_m, self._cell_east_m, n_east)
        self.counts: NDArray[np.int64] = np.zeros((n_north, n_east), dtype=np.int64)

    def add_disk(self, north_m: float, east_m: float, radius_m: float, delta: int = 1) -> int:
        """Add `delta` to every cell whose centre is within `radius_m` (inclusive) of a point.

        Returns the number of cells whose count was zero before (newly marked for a
        positive `delta`).
        """
        return int(
            _add_disk(
                self.counts,
                self._north_m,
                self._east_m,
                north_m,
                east_m,
                radius_m,
                self._north_lo_m,
                self._east_lo_m,
                self._cell_north_m,
                self._cell_east_m,
                delta,
            )
        )

    def layout(self) -> RasterLayout:
        """The cell centres, the area's low corner and the cell size."""
        return RasterLayout(
            self._north_m,
            self._east_m,
            self._north_lo_m,
            self._east_lo_m,
            self._cell_north_m,
            self._cell_east_m,
        )

    def disk(self, north_m: float, east_m: float, radius_m: float) -> NDArray[np.bool_]:
        """Cells whose centre is within `radius_m` (inclusive) of a point, raster-shaped."""
        dn = self._north_m[:, None] - north_m
        de = self._east_m[None, :] - east_m
        return np.asarray(dn * dn + de * de <= radius_m * radius_m)

    def cell_of(self, north_m: float, east_m: float) -> tuple[int, int]:
        """(row, column) of the cell holding a point, clipped to the raster."""
        rows, cols = self.counts.shape
        row = math.floor((north_m - self._north_lo_m) / self._cell_north_m)
        col = math.floor((east_m - self._east_lo_m) / self._cell_east_m)
        return min(max(row, 0), rows - 1), min(max(col, 0), cols - 1)

    def centres_m(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Cell centres, (north_m, east_m) each raster-shaped."""
        north_m, east_m = np.meshgrid(self._north_m, self._east_m, indexing="ij")
        return north_m, east_m

    @staticmethod
    def _centres_m(low_m: float, cell_m: float, n_cells: int) -> NDArray[np.float64]:
        return low_m + (np.arange(n_cells, dtype=np.float64) + 0.5) * cell_m

    def marked(self) -> NDArray[np.bool_]:
        """Cells with a positive count, same shape as the raster."""
        return np.asarray(self.counts > 0)


@kernel
def _add_disk(
    counts: NDArray[np.int64],
    cell_north_m: NDArray[np.float64],
    cell_east_m: NDArray[np.float64],
    north_m: float,
    east_m: float,
    radius_m: float,
    north_lo_m: float,
    east_lo_m: float,
    cell_size_north_m: float,
    cell_size_east_m: float,
    delta: int,
) -> int:
    # Compiled, and only over the window of cells that can intersect the disk: it runs
    # at the 5 Hz reading rate of every vehicle, twice per reading.
    first_row = max(math.floor((north_m - radius_m - north_lo_m) / cell_size_north_m), 0)
    last_row = min(
        math.ceil((north_m + radius_m - north_lo_m) / cell_size_north_m) + 1, counts.shape[0]
    )
    first_col = max(math.floor((east_m - radius_m - east_lo_m) / cell_size_east_m), 0)
    last_col = min(
        math.ceil((east_m + radius_m - east_lo_m) / cell_size_east_m) + 1, counts.shape[1]
    )
    r2 = radius_m * radius_m
    was_zero = 0
    for i in range(first_row, last_row):
        dn = cell_north_m[i] - north_m
        for j in range(first_col, last_col):
            de = cell_east_m[j] - east_m
            if dn * dn + de * de <= r2:
                if counts[i, j] == 0:
                    was_zero += 1
                counts[i, j] += delta
    return was_zero


class Coverage:
    """Where the primary sensor has looked, and which chromosome grid points that rules out.

    The searched ground is a raster of cells about a fifth of the scan radius wide: a cell
    is scanned once its centre lies inside the scan circle of some reading. The area is
    fully searched when every cell is scanned or was given up as out of reach (a waypoint
    the vehicle could not get to, see :meth:`mark_unreachable`), whatever the chromosome
    grid says: a grid too coarse for the sensor, or a taboo radius wider than the scan
    circle, leaves ground no reading has seen.

    Parameters
    ----------
    grid : ChromosomeGrid
        The chromosome grid; its points are the taboo candidates.
    scan_radius_m : float
        Radius of the scan circle, metres: the coverage fraction counts the area within
        it of any reading position.
    taboo_radius_m : float
        A grid point within this distance of a reading position counts as searched.
    cells_per_scan_radius : int
        Resolution of the coverage raster: its cells are about
        ``scan_radius_m / cells_per_scan_radius`` wide.
    """

    def __init__(
        self,
        grid: ChromosomeGrid,
        scan_radius_m: float,
        taboo_radius_m: float,
        cells_per_scan_radius: int = 5,
    ) -> None:
        area = grid.area
        cell_m = scan_radius_m / cells_per_scan_radius
        self._scan_radius_m = scan_radius_m
        self._taboo_radius_m = taboo_radius_m
        shape = (
            max(1, math.ceil((area.north_m[1] - area.north_m[0]) / cell_m)),
            max(1, math.ceil((area.east_m[1] - area.east_m[0]) / cell_m)),
        )
        self._area = area
        self._shape = shape
        self._scanned = CellRaster(area, *shape)
        self._given_up = CellRaster(area, *shape)
        self._searched_codes = CellRaster(area, grid.cells_per_axis, grid.cells_per_axis)
        # Cells neither scanned nor given up, kept as a count so that asking whether the
        # area is covered costs nothing at the reading rate.
        self._unsettled = shape[0] * shape[1]
        self._any_given_up = False

    @property
    def scan_radius_m(self) -> float:
        """Radius of the scan circle, metres."""
        return self._scan_radius_m

    def blank_raster(self) -> CellRaster:
        """An empty raster of the same cells as the searched ground (for other bookkeeping)."""
        return CellRaster(self._area, *self._shape)

    def mark_scan(self, north_m: float, east_m: float) -> None:
        """Record a reading taken at a position: its scan circle is searched."""
        newly = self._scanned.add_disk(north_m, east_m, self._scan_radius_m)
        if newly and self._any_given_up:
            self._unsettled = int(np.count_nonzero(~self._settled()))
        else:
            self._unsettled -= newly
        self._searched_codes.add_disk(north_m, east_m, self._taboo_radius_m)

    def mark_unreachable(self, north_m: float, east_m: float, radius_m: float) -> None:
        """Give up the ground within `radius_m` of a point no vehicle could get to.

        It counts as settled for :meth:`complete` (not as scanned for :meth:`fraction`),
        and the grid points within the taboo radius of the point as searched.
        """
        self._given_up.add_disk(north_m, east_m, radius_m)
        self._any_given_up = True
        self._unsettled = int(np.count_nonzero(~self._settled()))
        self._searched_codes.add_disk(north_m, east_m, self._taboo_radius_m)

    def fraction(self) -> float:
        """Fraction of the area covered by at least one scan circle, 0..1."""
        return float(self._scanned.marked().mean())

    def complete(self) -> bool:
        """Whether every cell of the area is scanned or given up as out of reach."""
        return self._unsettled == 0

    def nearest_unsearched(
        self,
        north_m: float,
        east_m: float,
        claimed: Sequence[tuple[float, float]] = (),
        min_distance_m: float = 0.0,
    ) -> tuple[float, float] | None:
        """The nearest unsettled cell centre at least `min_distance_m` from a point.

        If every unsettled cell is nearer than that, the farthest one. Cells within the
        scan radius of a `claimed` point (one a vehicle is already headed for, whose
        reading there will scan them) are passed over, unless nothing else is left.
        None when the area is covered.
        """
        if self.complete():
            return None
        open_cells = ~self._settled()
        free = open_cells.copy()
        for point in claimed:
            free &= ~self._scanned.disk(*point, self._scan_radius_m)
        if free.any():
            open_cells = free
        cell_north_m, cell_east_m = self._scanned.centres_m()
        d2 = (cell_north_m - north_m) ** 2 + (cell_east_m - east_m) ** 2
        far_enough = open_cells & (d2 >= min_distance_m**2)
        if far_enough.any():
            index = int(np.argmin(np.where(far_enough, d2, np.inf)))
        else:
            index = int(np.argmax(np.where(open_cells, d2, -np.inf)))
        return float(cell_north_m.flat[index]), float(cell_east_m.flat[index])

    def settled_at(self, north_m: float, east_m: float) -> bool:
        """Whether the cell holding a point of the area is scanned or given up."""
        row, col = self._scanned.cell_of(north_m, east_m)
        return bool(self._scanned.counts[row, col] > 0 or self._given_up.counts[row, col] > 0)

    def searched_codes(self) -> NDArray[np.bool_]:
        """Per chromosome code (flat index), whether a reading was taken within the taboo radius."""
        return self._searched_codes.marked().ravel()

    def _settled(self) -> NDArray[np.bool_]:
        return np.asarray(self._scanned.marked() | self._given_up.marked())


class TabooList:
    """The paper's taboo list: grid points generated or searched may not be generated again.

    Parameters
    ----------
    grid : ChromosomeGrid
        The chromosome grid.
    coverage : Coverage
        The searched area, shared with the strategy that records the readings.
    taboo_radius_m : float
        A candidate within this distance of a generated point is rejected.
    """

    def __init__(self, grid: ChromosomeGrid, coverage: Coverage, taboo_radius_m: float) -> None:
        self._grid = grid
        self._coverage = coverage
        self._taboo_radius_m = taboo_radius_m
        self._generated = CellRaster(grid.area, grid.cells_per_axis, grid.cells_per_axis)

    def add_generated(self, code: int) -> None:
        """Taboo the neighbourhood of a newly generated point."""
        self._generated.add_disk(*self._grid.decode(code), self._taboo_radius_m)

    def release_generated(self, code: int) -> None:
        """Undo :meth:`add_generated` for a point that will not be flown after all."""
        self._generated.add_disk(*self._grid.decode(code), self._taboo_radius_m, delta=-1)

    def tabooed(self) -> NDArray[np.bool_]:
        """Per code, whether it lies within the taboo radius of a generated or searched point."""
        return np.asarray(self._generated.marked().ravel() | self._coverage.searched_codes())

    def is_tabooed(self, code: int) -> bool:
        """Whether one code is tabooed."""
        return bool(self.tabooed()[code])

    def exhausted(self) -> bool:
        """Whether no untabooed grid point is left: the pattern has nothing left to generate."""
        return bool(self.tabooed().all())
