"""Binary chromosomes of the paper: `bits_per_axis` bits per axis, decoded to a grid.

A chromosome is an unsigned integer of ``2 * bits_per_axis`` bits. Its high half is the
north index and its low half the east index (the paper's x and y; local NED has x north):
``code = i_north * 2**bits_per_axis + i_east``. The area is cut into
``2**bits_per_axis`` equal cells per axis and a code decodes to the centre of its cell, so
the grid points sit half a cell in from the edges (for 4 bits over 0..4000 m: 125, 375, ...,
3875 m) and every point of the area is within half a cell of its nearest code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from protocol.mission_file import Area

MAX_MUTATION_RATE = 0.5
"""Per-bit flip probability of the blind search: makes the child uniform over the grid."""


@dataclass(frozen=True)
class ChromosomeGrid:
    """The decoding grid of the chromosomes over a search area.

    Parameters
    ----------
    area : Area
        The area the grid covers.
    bits_per_axis : int
        Bits per axis; the chromosome has twice as many.
    """

    area: Area
    bits_per_axis: int

    @property
    def n_bits(self) -> int:
        """Bits of a chromosome."""
        return 2 * self.bits_per_axis

    @property
    def cells_per_axis(self) -> int:
        """Grid points along each axis."""
        return 1 << self.bits_per_axis

    @property
    def n_codes(self) -> int:
        """Number of distinct chromosomes (grid points)."""
        return 1 << self.n_bits

    @property
    def spacing_north_m(self) -> float:
        """Distance between neighbouring grid points along north, metres."""
        return (self.area.north_m[1] - self.area.north_m[0]) / self.cells_per_axis

    @property
    def spacing_east_m(self) -> float:
        """Distance between neighbouring grid points along east, metres."""
        return (self.area.east_m[1] - self.area.east_m[0]) / self.cells_per_axis

    def decode(self, code: int) -> tuple[float, float]:
        """The grid point of a chromosome: the centre of its cell, (north_m, east_m)."""
        if not 0 <= code < self.n_codes:
            raise ValueError(f"chromosome {code} outside 0..{self.n_codes - 1}")
        i_north, i_east = divmod(code, self.cells_per_axis)
        return (
            self.area.north_m[0] + (i_north + 0.5) * self.spacing_north_m,
            self.area.east_m[0] + (i_east + 0.5) * self.spacing_east_m,
        )

    def encode(self, north_m: float, east_m: float) -> int:
        """The chromosome whose grid point is nearest to a point (anywhere, even outside).

        The cells are the Voronoi cells of the grid points (per axis, clipped to the
        edge cells outside the area), so the nearest code is the cell the point falls in.
        """
        return self._index(north_m, self.area.north_m[0], self.spacing_north_m) * (
            self.cells_per_axis
        ) + self._index(east_m, self.area.east_m[0], self.spacing_east_m)

    def _index(self, value_m: float, low_m: float, spacing_m: float) -> int:
        return min(max(math.floor((value_m - low_m) / spacing_m), 0), self.cells_per_axis - 1)

    def points(self) -> NDArray[np.float64]:
        """All grid points, shape (n_codes, 2) as (north_m, east_m), row i decodes code i."""
        return np.array([self.decode(code) for code in range(self.n_codes)])


def mutate(code: int, rate: float, n_bits: int, rng: np.random.Generator) -> int:
    """Flip each of the `n_bits` bits of a chromosome independently with probability `rate`.

    At ``rate = 0.5`` the child is uniform over all codes whatever the parent: the
    paper's maximum mutation, under which any (even all) of the bits may change.
    """
    flips = rng.random(n_bits) < rate
    mask = int(np.dot(flips, 1 << np.arange(n_bits)))
    return code ^ mask


def to_gray(index: int) -> int:
    """The reflected binary (Gray) code of an axis index: neighbours differ in one bit."""
    return index ^ (index >> 1)


def from_gray(gray: int) -> int:
    """The axis index of a Gray code (inverse of :func:`to_gray`)."""
    index = 0
    while gray:
        index ^= gray
        gray >>= 1
    return index
