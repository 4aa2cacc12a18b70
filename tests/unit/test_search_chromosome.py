"""Chromosome coding (decode, nearest-code encode), mutation and the adaptive mutation rate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gcs.search.chromosome import MAX_MUTATION_RATE, ChromosomeGrid, mutate
from gcs.search.pinpoint import adaptive_mutation_rate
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


def test_adaptive_rate_is_maximum_at_zero_fitness_and_zero_at_full_fitness() -> None:
    assert adaptive_mutation_rate(0.0) == MAX_MUTATION_RATE == 0.5
    assert adaptive_mutation_rate(1.0) == 0.0
    assert adaptive_mutation_rate(0.6) == pytest.approx(0.2)


@given(st.floats(0, 1), st.floats(0, 1))
def test_adaptive_rate_falls_as_fitness_rises(low: float, high: float) -> None:
    low, high = sorted((low, high))
    assert adaptive_mutation_rate(high) <= adaptive_mutation_rate(low)


def test_adaptive_rate_flips_fewer_bits_as_fitness_rises() -> None:
    rng = np.random.default_rng(3)

    def mean_flipped_bits(fitness: float) -> float:
        rate = adaptive_mutation_rate(fitness)
        return float(np.mean([bin(mutate(0, rate, 8, rng)).count("1") for _ in range(4000)]))

    flipped = [mean_flipped_bits(f) for f in (0.0, 0.5, 0.9)]
    assert flipped == sorted(flipped, reverse=True)
    assert flipped[0] == pytest.approx(4.0, abs=0.1)
    assert flipped[2] == pytest.approx(0.4, abs=0.05)
