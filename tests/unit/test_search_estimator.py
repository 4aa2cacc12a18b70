"""Least-squares centre estimate from fitness readings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.search.estimator import (
    check_radius,
    fit_centre,
    max_bearing_gap_rad,
    principal_mirror,
    robust_fit_centre,
)
from geometry.circles import fitness

TARGET = np.array([2600.0, 2900.0])
RADIUS_M = 250.0


def pass_positions(
    direction_deg: float, offset_m: float, half_length_m: float = 700.0
) -> np.ndarray:
    """Reading positions every 8.4 m (5 Hz at 42 m/s) on a straight pass near the target."""
    u = np.array([math.cos(math.radians(direction_deg)), math.sin(math.radians(direction_deg))])
    normal = np.array([-u[1], u[0]])
    s = np.arange(-half_length_m, half_length_m, 8.4)
    return TARGET + offset_m * normal + s[:, None] * u


def readings(
    positions: np.ndarray, rng: np.random.Generator, fitness_sigma: float, position_sigma_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fitness at the true positions, reported with noisy fitness and noisy positions."""
    true_f = fitness(np.hypot(*(positions - TARGET).T), RADIUS_M, RADIUS_M)
    # The sensor sees nothing out of range; in range its value is noisy.
    noisy_f = np.where(
        true_f > 0, np.clip(true_f + rng.normal(0, fitness_sigma, true_f.shape), 0, 1), 0.0
    )
    reported = positions + rng.normal(0, position_sigma_m, positions.shape)
    return reported[:, 0], reported[:, 1], noisy_f


def fit(north_m: np.ndarray, east_m: np.ndarray, f: np.ndarray, start: tuple[float, float]):
    return fit_centre(north_m, east_m, f, RADIUS_M, RADIUS_M, [start], 0.01)


def test_two_noisy_crossing_passes_place_the_centre_within_10_m() -> None:
    errors, sigmas = [], []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        positions = np.vstack([pass_positions(20.0, 60.0), pass_positions(120.0, -90.0)])
        n, e, f = readings(positions, rng, fitness_sigma=0.03, position_sigma_m=5.0)
        positive = f > 0
        start = (float(n[positive].mean()), float(e[positive].mean()))
        result = fit(n, e, f, start)
        errors.append(math.dist((result.north_m, result.east_m), TARGET))
        sigmas.append(result.sigma_m)
    # Measured: mean error about 2 m, worst under 5 m, sigma about 2 m.
    assert max(errors) < 10.0
    assert np.mean(errors) < 5.0
    # The covariance sigma is an honest scale of the error, not zero nor wildly large.
    assert 0.3 < np.mean(errors) / np.mean(sigmas) < 3.0


def test_estimate_beats_the_grid_from_a_single_grazing_pass() -> None:
    rng = np.random.default_rng(4)
    n, e, f = readings(pass_positions(0.0, 300.0), rng, fitness_sigma=0.01, position_sigma_m=0.0)
    positive = f > 0
    start = (float(n[positive].mean()), float(e[positive].mean()) - 100.0)
    result = fit(n, e, f, start)
    assert math.dist((result.north_m, result.east_m), TARGET) < 30.0


def test_zero_readings_and_the_mirror_start_resolve_the_single_pass_ambiguity() -> None:
    rng = np.random.default_rng(5)
    n, e, f = readings(pass_positions(0.0, 200.0), rng, fitness_sigma=0.0, position_sigma_m=0.0)
    positive = f > 0
    wrong_side = principal_mirror(*TARGET, n[positive], e[positive])
    assert math.dist(wrong_side, TARGET) == pytest.approx(400.0, abs=1.0)
    # Positive readings alone fit the mirror image as well as the truth ...
    mirror_only = fit(n[positive], e[positive], f[positive], wrong_side)
    assert math.dist((mirror_only.north_m, mirror_only.east_m), TARGET) > 300.0
    # ... a zero reading on the mirror side rules it out, given both starts.
    zero_n = np.append(n, wrong_side[0])
    zero_e = np.append(e, wrong_side[1])
    zero_f = np.append(f, 0.0)
    both = fit_centre(
        zero_n, zero_e, zero_f, RADIUS_M, RADIUS_M, [wrong_side, (2600.0, 3050.0)], 0.01
    )
    assert math.dist((both.north_m, both.east_m), TARGET) < 5.0


def test_sigma_is_infinite_when_the_readings_do_not_fix_the_centre() -> None:
    # Three readings out of range of every plausible centre: nothing constrains it.
    result = fit_centre(
        [0.0, 10.0, 20.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 250, 250, [(2000.0, 2000.0)], 0.01
    )
    assert math.isinf(result.sigma_m)


def test_fit_needs_three_readings() -> None:
    with pytest.raises(ValueError):
        fit_centre([0.0, 1.0], [0.0, 1.0], [0.5, 0.5], 250, 250, [(0.0, 0.0)], 0.01)


def test_bearing_gap_tells_one_pass_from_two_directions() -> None:
    one_pass = pass_positions(0.0, 0.0)
    crossing = np.vstack([one_pass, pass_positions(90.0, 0.0)])
    offset_pass = pass_positions(0.0, 100.0)
    assert max_bearing_gap_rad(*TARGET, *one_pass.T) == pytest.approx(math.pi, abs=0.05)
    assert max_bearing_gap_rad(*TARGET, *crossing.T) == pytest.approx(math.pi / 2, abs=0.05)
    assert max_bearing_gap_rad(*TARGET, *offset_pass.T) > math.pi
    assert max_bearing_gap_rad(0.0, 0.0, [], []) == 2 * math.pi


def test_a_fit_of_a_target_of_another_radius_is_told_apart_from_sensor_noise() -> None:
    positions = np.vstack([pass_positions(20.0, 60.0), pass_positions(120.0, -90.0)])
    distance_m = np.hypot(*(positions - TARGET).T)
    for seed in range(5):
        rng = np.random.default_rng(seed)
        # Right radius, noisy sensor (0.05 leaves an rms residual like a misfit's).
        n, e, f = readings(positions, rng, fitness_sigma=0.05, position_sigma_m=0.0)
        right = fit(n, e, f, tuple(TARGET + 50.0))
        assert check_radius(n, e, f, RADIUS_M, RADIUS_M, right, 0.01).misfit_f < 5.0
        # A 350 m target read as a 250 m one: a tight fit far off, a large F.
        f = fitness(distance_m, RADIUS_M, 350.0)
        f = np.where(f > 0, np.clip(f + rng.normal(0, 0.02, f.shape), 1e-3, 1), 0.0)
        wrong = fit(positions[:, 0], positions[:, 1], f, tuple(TARGET + 50.0))
        assert wrong.sigma_m < 15.0 and math.dist((wrong.north_m, wrong.east_m), TARGET) > 50.0
        check = check_radius(positions[:, 0], positions[:, 1], f, RADIUS_M, RADIUS_M, wrong, 0.01)
        assert check.misfit_f > 100.0
        # The free fit finds both the size and the centre.
        assert abs(check.radius_m - 350.0) < 20.0
        assert math.dist((check.north_m, check.east_m), TARGET) < 15.0


def test_the_robust_fit_rejects_a_false_alarm_and_a_missed_reading() -> None:
    positions = np.vstack([pass_positions(20.0, 60.0), pass_positions(120.0, -90.0)])
    n, e, f = readings(positions, np.random.default_rng(0), 0.0, 0.0)
    exact = f.copy()
    # A false alarm where the sensor sees nothing, and a miss where it reads 0.8.
    false_alarm = int(np.flatnonzero(exact == 0.0)[5])
    miss = int(np.argmin(np.abs(exact - 0.8)))
    f[false_alarm], f[miss] = 0.95, 0.0
    start = (float(TARGET[0]) + 40.0, float(TARGET[1]) - 30.0)
    robust = robust_fit_centre(n, e, f, RADIUS_M, RADIUS_M, [start], 0.01, 0.3)
    assert math.dist((robust.fit.north_m, robust.fit.east_m), TARGET) < 0.01
    assert not robust.inlier[false_alarm] and not robust.inlier[miss]
    assert np.count_nonzero(~robust.inlier) == 2
    assert robust.explained_positive == np.count_nonzero(exact > 0.0) - 1
    # Plain least squares is dragged off the centre by the two.
    plain = fit(n, e, f, start)
    assert math.dist((plain.north_m, plain.east_m), TARGET) > 1.0


def test_robust_and_plain_fits_agree_on_readings_the_model_explains() -> None:
    positions = np.vstack([pass_positions(20.0, 60.0), pass_positions(120.0, -90.0)])
    n, e, f = readings(positions, np.random.default_rng(0), 0.0, 0.0)
    start = (float(TARGET[0]) + 40.0, float(TARGET[1]) - 30.0)
    robust = robust_fit_centre(n, e, f, RADIUS_M, RADIUS_M, [start], 0.01, 0.3)
    plain = fit(n, e, f, start)
    assert robust.inlier.all()
    assert math.dist((robust.fit.north_m, robust.fit.east_m), (plain.north_m, plain.east_m)) < 1e-3
