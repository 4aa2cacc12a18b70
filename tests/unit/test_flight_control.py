"""The four PID loops: limits, anti-windup, straight flight and a 90-degree turn."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simfleet.flight_control import AutopilotGains, PidGains, pack_gains, pid_step
from simfleet.model import S, discretise, puma_model
from simfleet.puma_data import load_puma_tables
from simfleet.sim import (
    DEFAULT_CONTROL_DT_S,
    DEFAULT_PHYSICS_SUBSTEPS,
    Steering,
    VehicleConfig,
    fly,
    pack_config,
    trimmed_state,
)
from simfleet.world import World

ALT_M = 1228.65


def one_loop(kp: float, ki: float, limit: float) -> AutopilotGains:
    g = PidGains(kp=kp, ki=ki, kd=0.0, limit_rad=limit)
    return AutopilotGains(altitude=g, surge=g, sway=g, yaw=g)


def test_output_is_limited_and_the_integral_freezes_while_saturated() -> None:
    gains = pack_gains([one_loop(kp=1.0, ki=1.0, limit=0.05)])
    integral = np.zeros((1, 4))
    error = np.full((1, 4), 1.0)
    for _ in range(10):
        controls, integral = pid_step(gains, integral, error, np.zeros((1, 4)), 0.2)
    assert np.all(np.abs(controls) == pytest.approx(0.05))
    assert np.all(integral == 0.0)  # saturated from the first step: nothing wound up
    # Saturated high with an error that says "less": that error integrates (unwinds).
    wound = np.full((1, 4), 0.2)
    _, unwound = pid_step(gains, wound, np.full((1, 4), -0.01), np.zeros((1, 4)), 0.2)
    assert np.all(unwound == pytest.approx(0.2 - 0.002))


def test_each_loop_drives_its_control_with_the_sign_of_the_puma_tables() -> None:
    # A positive error in every loop: climb, speed up, move right, yaw right.
    gains = pack_gains([one_loop(kp=0.01, ki=0.0, limit=1.0)])
    controls, _ = pid_step(gains, np.zeros((1, 4)), np.ones((1, 4)), np.zeros((1, 4)), 0.2)
    b = puma_model(load_puma_tables()).b
    # theta0: w_dot < 0 (climb); theta1s: u_dot > 0; theta1c: p_dot > 0; theta0T: r_dot > 0.
    assert b[S.W, 0] * controls[0, 0] < 0
    assert b[S.U, 1] * controls[0, 1] > 0
    assert b[S.P, 2] * controls[0, 2] > 0
    assert b[S.R, 3] * controls[0, 3] > 0


@pytest.fixture(scope="module")
def dm():
    return discretise(
        puma_model(load_puma_tables()), DEFAULT_CONTROL_DT_S, DEFAULT_PHYSICS_SUBSTEPS
    )


def run(dm, seconds: float, target_east_m: float, upset: dict[int, float] | None = None):
    """Fly toward a far target; returns per step (x, position), steps of dm.control_dt_s."""
    cfg = pack_config([VehicleConfig()], dm.controller_dt_s)
    state = trimmed_state(dm, np.zeros(1), np.zeros(1), np.array([ALT_M]), np.zeros(1))
    for index, value in (upset or {}).items():
        state.x[0, index] = value
    north = 1e6 if target_east_m == 0.0 else 0.0
    steering = Steering(
        np.array([north]), np.array([target_east_m]), np.array([ALT_M]), np.array([False])
    )
    xs, pos = [], []
    for _ in range(round(seconds / dm.control_dt_s)):
        state = fly(dm, cfg, World(), state, steering)
        xs.append(state.x[0].copy())
        pos.append(state.position_ned_m[0].copy())
    return np.array(xs), np.array(pos)


def test_straight_flight_recovers_from_an_upset_and_holds_speed_and_altitude(dm) -> None:
    upset = {S.U: -3.0, S.V: 2.0, S.W: 1.5, S.PHI: math.radians(5.0), S.THETA: math.radians(3.0)}
    x, pos = run(dm, 300.0, 0.0, upset)
    settled = slice(round(60.0 / dm.control_dt_s), None)
    assert np.max(np.abs(x[settled, S.U])) < 1.0  # within 1 m/s of 42.08 m/s
    assert np.max(np.abs(-pos[:, 2] - ALT_M)) < 10.0  # within 10 m all along
    assert np.max(np.abs(np.degrees(x[settled, S.PSI]))) < 2.0


def test_90_degree_turn_settles_without_overshoot_within_the_linear_range(dm) -> None:
    x, pos = run(dm, 120.0, 1e6)
    psi_deg = np.degrees(x[:, S.PSI])
    assert psi_deg.max() < 90.0 + 10.0  # overshoot under 10 deg
    assert abs(psi_deg[-1] - 90.0) < 2.0  # settled
    assert np.max(np.abs(x[:, S.U])) < 1.0  # speed held within 1 m/s through the turn
    assert np.max(np.abs(-pos[:, 2] - ALT_M)) < 10.0
    # Small-perturbation range kept (see README): bank, pitch, sideslip velocity.
    assert np.max(np.abs(np.degrees(x[:, S.PHI]))) < 25.0
    assert np.max(np.abs(np.degrees(x[:, S.THETA]))) < 5.0
    assert np.max(np.abs(x[:, S.V])) < 2.0


def test_a_300_m_climb_and_descent_are_flown_at_the_climb_rate_within_the_linear_range(dm) -> None:
    config = VehicleConfig()
    cfg = pack_config([config], dm.controller_dt_s)
    state = trimmed_state(dm, np.zeros(1), np.zeros(1), np.array([ALT_M]), np.zeros(1))
    steps = round(250.0 / dm.control_dt_s)
    nominal_s = 300.0 / config.climb_rate_mps
    for target_m in (ALT_M + 300.0, ALT_M):
        steering = Steering(np.array([1e6]), np.zeros(1), np.array([target_m]), np.array([False]))
        start_m = -state.position_ned_m[0, 2]
        altitude, xs, controls = [], [], []
        for _ in range(steps):
            state = fly(dm, cfg, World(), state, steering)
            altitude.append(-state.position_ned_m[0, 2])
            xs.append(state.x[0].copy())
            controls.append(state.controls[0].copy())
        altitude_m, x = np.array(altitude), np.array(xs)
        progress = (altitude_m - start_m) / (target_m - start_m)
        reached_s = (np.argmax(progress >= 295.0 / 300.0) + 1) * dm.control_dt_s
        assert nominal_s - 5.0 < reached_s < nominal_s + 10.0  # at about the rate limit
        assert abs(altitude_m[-1] - target_m) < 1.0  # settled
        assert np.max(progress) < 1.0 + 10.0 / 300.0  # overshoot under 10 m
        # Small-perturbation range kept (see README), climb rate w included.
        assert np.max(np.abs(np.degrees(x[:, S.PHI]))) < 25.0
        assert np.max(np.abs(np.degrees(x[:, S.THETA]))) < 5.0
        assert np.max(np.abs(x[:, S.V])) < 2.0
        assert np.max(np.abs(x[:, S.W])) < 1.2 * config.climb_rate_mps
        assert np.max(np.abs(controls)) < 0.05
