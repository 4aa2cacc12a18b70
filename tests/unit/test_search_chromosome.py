"""Chromosome coding (decode, nearest-code encode, Gray code) and the two mutations."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gcs.search.chromosome import MAX_MUTATION_RATE, ChromosomeGrid, from_gray, mutate, to_gray
from gcs.search.estimator import distance_for_fitness_m
from gcs.search.pinpoint import BestGuess, adaptive_mutation
from protocol.mission_file import Area

GRID = ChromosomeGrid(Area(north_m=(0.0, 4000.0), east_m=(0.0, 4000.0)), bits_per_axis=4)
ODD_GRID = ChromosomeGrid(Area(north_m=(-500.0, 2500.0), east_m=(100.0, 900.0)), 3)
grids = st.sampled_from([GRID, ODD_GRID])


def test_paper_grid_is_8_bits_16_by_16_at_cell_centres() -> None:
    assert (GRID.n_bits, GRID.cells_per_axis, GRID.n_codes) == (8, 16, 256)
    assert GRID.decode(0) == (125.0, 125.0)
    assert GRID.decode(255) == (3875.0, 3875.0)
    # High nibble north, low nibble east.
    assert GRID.decode(0b0001_0000) == (375.0, 125.0)
    assert GRID.decode(0b0000_0001) == (125.0, 375.0)


def test_decode_rejects_codes_outside_the_chromosome() -> None:
    with pytest.raises(ValueError):
        GRID.decode(256)


@given(grids, st.data())
def test_encode_of_decode_is_identity(grid: ChromosomeGrid, data: st.DataObject) -> None:
    code = data.draw(st.integers(0, grid.n_codes - 1))
    assert grid.encode(*grid.decode(code)) == code


@given(grids, st.floats(-3000, 7000), st.floats(-3000, 7000))
def test_decode_of_encode_is_the_nearest_grid_point(
    grid: ChromosomeGrid, north_m: float, east_m: float
) -> None:
    nearest = np.hypot(*(grid.points() - [north_m, east_m]).T).min()
    assert math.dist(grid.decode(grid.encode(north_m, east_m)), (north_m, east_m)) <= (
        nearest + 1e-6
    )


def test_points_row_i_decodes_code_i() -> None:
    points = ODD_GRID.points()
    assert points.shape == (64, 2)
    assert all(tuple(points[c]) == ODD_GRID.decode(c) for c in range(64))


@given(st.integers(0, 255), st.integers(0, 2**32 - 1))
def test_mutation_at_rate_zero_keeps_and_at_rate_one_complements(code: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    assert mutate(code, 0.0, 8, rng) == code
    assert mutate(code, 1.0, 8, rng) == code ^ 0xFF


def test_maximum_mutation_makes_the_child_uniform_whatever_the_parent() -> None:
    rng = np.random.default_rng(7)
    children = [mutate(0b1010_0101, MAX_MUTATION_RATE, 8, rng) for _ in range(25_600)]
    counts = np.bincount(children, minlength=256)
    # 100 expected per code; a chi-square of 256 dof stays well below 400 unless biased.
    assert ((counts - 100.0) ** 2 / 100.0).sum() < 400.0
    # Any of the 8 bits may change, all of them at once included.
    assert counts[0b0101_1010] > 0


@given(st.integers(0, 255))
def test_gray_code_round_trips_and_neighbours_differ_in_one_bit(index: int) -> None:
    assert from_gray(to_gray(index)) == index
    assert bin(to_gray(index) ^ to_gray(index + 1)).count("1") == 1


def children_distances_m(fitness_value: float, rng: np.random.Generator, n: int = 2000):
    """Distances to the target of children of best guesses read at that fitness.

    The target is anywhere in the area's interior; the best reading lies at the distance
    d(f) the fitness law gives, in any direction.
    """
    d_m = distance_for_fitness_m(fitness_value, 250.0, 250.0)
    distances = []
    for _ in range(n):
        target = rng.uniform(500.0, 3500.0, 2)
        bearing = rng.uniform(0.0, 2.0 * math.pi)
        read_at = target + d_m * np.array([math.cos(bearing), math.sin(bearing)])
        best = BestGuess(GRID.encode(*read_at), fitness_value, *read_at)
        child = adaptive_mutation(best, GRID, 250.0, 250.0, rng)
        distances.append(math.dist(GRID.decode(child), target))
    return np.array(distances)


def test_adaptive_mutation_points_converge_on_the_centre_as_fitness_rises() -> None:
    # Measured (2000 children each, 250 m grid): median distance to the target 603 m at
    # f = 0.01, 497 m at 0.3, 358 m at 0.5, 311 m at 1 (the grid's neighbours of the best
    # cell); the old per-bit 0.5 (1 - f) law gave 1774, 1503, 1114 and 100 m (at f = 1 it
    # re-sent the best guess itself every time).
    rng = np.random.default_rng(11)
    fitnesses = (0.01, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0)
    medians = [float(np.median(children_distances_m(f, rng))) for f in fitnesses]
    # Falling with fitness (within the sampling noise of a median of 2000).
    assert all(later <= earlier + 15.0 for earlier, later in itertools.pairwise(medians))
    spacing_m = GRID.spacing_north_m
    for f, median in zip(fitnesses, medians, strict=True):
        assert median <= distance_for_fitness_m(f, 250.0, 250.0) + 1.5 * spacing_m
    assert medians[-1] <= 1.3 * spacing_m


@given(st.integers(0, 255), st.floats(0.0, 1.0), st.integers(0, 2**32 - 1))
def test_adaptive_mutation_moves_within_the_distance_left_and_never_resends_the_parent(
    code: int, fitness_value: float, seed: int
) -> None:
    best = BestGuess(code, fitness_value, *GRID.decode(code))
    child = adaptive_mutation(best, GRID, 250.0, 250.0, np.random.default_rng(seed))
    reach = max(1, math.ceil(distance_for_fitness_m(fitness_value, 250.0, 250.0) / 250.0))
    (pn, pe), (cn, ce) = divmod(code, 16), divmod(child, 16)
    assert child != code
    assert abs(cn - pn) <= reach and abs(ce - pe) <= reach
