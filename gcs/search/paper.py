"""The paper's blind search: maximum mutation with a taboo list (sec. 2.5, Fig. 9)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gcs.search.chromosome import MAX_MUTATION_RATE, ChromosomeGrid, mutate
from gcs.search.coverage import TabooList


class TabooEvolutionarySearch:
    """Search points from maximally mutated chromosomes, rejecting tabooed ones.

    Each vehicle's next chromosome is its previous one mutated at the maximum rate (every
    bit flips with probability 0.5, so any of the 8 bits may change); a candidate whose
    grid point is within the taboo radius of a point already generated or already
    searched is rejected and regenerated from the same parent. When no untabooed grid
    point is left the pattern is exhausted (the area is fully searched only once the
    coverage raster says so, see :class:`~gcs.search.coverage.Coverage`).

    Parameters
    ----------
    grid : ChromosomeGrid
        The chromosome grid.
    taboo : TabooList
        The taboo list (it sees the searched area through the shared coverage).
    rng : numpy.random.Generator
        The strategy's seeded generator.
    """

    def __init__(self, grid: ChromosomeGrid, taboo: TabooList, rng: np.random.Generator) -> None:
        self._grid = grid
        self._taboo = taboo
        self._rng = rng
        self._parents: dict[int, int] = {}
        self.rejections = 0

    def next_point(
        self, vehicle_id: int, from_north_m: float, from_east_m: float
    ) -> tuple[float, float] | None:
        """A fresh untabooed grid point, or None when none is left."""
        tabooed = self._taboo.tabooed()
        if tabooed.all():
            return None
        # The first parent is the code under the vehicle; at rate 0.5 it does not matter.
        parent = self._parents.get(vehicle_id, self._grid.encode(from_north_m, from_east_m))
        # Terminates: some code is free and each draw is uniform over all codes.
        while tabooed[child := mutate(parent, MAX_MUTATION_RATE, self._grid.n_bits, self._rng)]:
            self.rejections += 1
        self._parents[vehicle_id] = child
        self._taboo.add_generated(child)
        return self._grid.decode(child)

    def release(
        self,
        vehicle_id: int,
        points: Sequence[tuple[float, float]],
        last_position: tuple[float, float] | None,
    ) -> None:
        """Lift the taboo of generated points that will not be flown."""
        for north_m, east_m in points:
            self._taboo.release_generated(self._grid.encode(north_m, east_m))

    def exhausted(self) -> bool:
        """Whether every grid point is tabooed."""
        return self._taboo.exhausted()
