"""The Puma model: Padfield's numbers, the 81.8 kt trim, discretisation, Euler transformation."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from simfleet.model import (
    PAPER_TRIM_SPEED_MPS,
    S,
    discretise,
    interpolate_table,
    ned_velocity_mps,
    propagate,
    puma_model,
)
from simfleet.puma_data import load_puma_tables

DATA = load_puma_tables()


def table(speed_kt: float):
    return next(t for t in DATA.tables if t.speed_kt == speed_kt)


def test_eigenvalues_at_80_kt_match_padfield() -> None:
    eig = np.linalg.eigvals(table(80.0).a8)
    # shared/puma/README.md (the project brief), from Padfield Appendix 4B.3.
    expected = [
        -1.517,
        -0.926 + 1.050j,
        -0.926 - 1.050j,
        -0.184 + 1.054j,
        -0.184 - 1.054j,
        -0.136,
        -0.0084 + 0.207j,
        -0.0084 - 0.207j,
    ]
    for value in expected:
        assert np.min(np.abs(eig - value)) < 2e-3, value


def test_nine_state_model_keeps_the_eigenvalues_and_adds_heading() -> None:
    model = puma_model(DATA, speed_kt=80.0)
    eig9 = np.sort_complex(np.linalg.eigvals(model.a))
    eig8 = np.sort_complex(np.append(np.linalg.eigvals(table(80.0).a8), 0.0))
    np.testing.assert_allclose(eig9, eig8, atol=1e-9)
    # psi appears in no row: heading is free, so straight flight trims at any heading.
    assert not np.any(model.a[:, S.PSI])


def test_81_8_kt_is_80_kt_plus_0_09_toward_100_kt() -> None:
    mid = interpolate_table(DATA, 81.8)
    np.testing.assert_allclose(
        mid.a8, table(80.0).a8 + 0.09 * (table(100.0).a8 - table(80.0).a8), atol=1e-12
    )
    with pytest.raises(ValueError):
        interpolate_table(DATA, 150.0)


def test_trim_attitude_comes_from_the_kinematic_rows() -> None:
    model = puma_model(DATA, speed_kt=80.0)
    # theta_dot row of the 80 kt table: 0.9997 q - 0.0244 r -> phi_e = asin(0.0244).
    assert model.trim_phi_rad == pytest.approx(math.asin(0.0244), abs=2e-4)
    assert abs(model.trim_theta_rad) < 0.01
    assert math.hypot(model.trim_u_mps, model.trim_w_mps) == pytest.approx(PAPER_TRIM_SPEED_MPS)


@pytest.mark.parametrize("psi_deg", [0.0, 90.0, -135.0, 180.0])
def test_trim_flies_level_at_trim_speed_along_the_heading(psi_deg: float) -> None:
    model = puma_model(DATA)
    x = np.zeros(9)
    x[S.PSI] = math.radians(psi_deg)
    v = ned_velocity_mps(model, x)
    assert v[2] == pytest.approx(0.0, abs=1e-9)
    assert math.hypot(v[0], v[1]) == pytest.approx(PAPER_TRIM_SPEED_MPS, abs=1e-3)
    track = math.atan2(v[1], v[0])
    assert abs(math.remainder(track - math.radians(psi_deg), 2 * math.pi)) < 1e-3


def test_euler_transformation_bank_and_pitch() -> None:
    model = puma_model(DATA)
    x = np.zeros(9)
    x[S.THETA] = 0.1 - model.trim_theta_rad  # nose up 0.1 rad in total
    x[S.PHI] = -model.trim_phi_rad
    x[S.W] = -model.trim_w_mps
    v = ned_velocity_mps(model, x)
    # Body x axis pitched up: forward speed climbs (down negative).
    assert v[2] == pytest.approx(-model.trim_u_mps * math.sin(0.1), rel=1e-9)
    assert v[0] == pytest.approx(model.trim_u_mps * math.cos(0.1), rel=1e-9)


def test_zero_order_hold_is_python_controls_c2d() -> None:
    model = puma_model(DATA)
    dm = discretise(model, 0.2, 4)
    reference = control.c2d(
        control.ss(model.a, model.b, np.eye(9), np.zeros((9, 4))), dm.physics_dt_s
    )
    np.testing.assert_allclose(dm.ad, reference.A, atol=1e-12)
    np.testing.assert_allclose(dm.bd, reference.B, atol=1e-12)


def test_zero_order_hold_is_exact_for_held_inputs() -> None:
    model = puma_model(DATA)
    dm = discretise(model, 0.2, 4)
    rng = np.random.default_rng(5)
    x0, u = rng.normal(0, 0.05, 9), rng.normal(0, 0.01, 4)
    flown = solve_ivp(
        lambda _t, x: model.a @ x + model.b @ u,
        (0.0, dm.physics_dt_s),
        x0,
        rtol=1e-12,
        atol=1e-14,
    )
    np.testing.assert_allclose(dm.ad @ x0 + dm.bd @ u, flown.y[:, -1], atol=1e-10)


def test_propagate_matches_repeated_physics_steps() -> None:
    model = puma_model(DATA)
    dm = discretise(model, 0.2, 5)
    rng = np.random.default_rng(3)
    x = rng.normal(0, 0.05, size=(3, 9))
    c = rng.normal(0, 0.01, size=(3, 4))
    prop = propagate(dm, x, c, ned_velocity_mps(model, x))
    step = x
    for _ in range(5):
        step = step @ dm.ad.T + c @ dm.bd.T
    np.testing.assert_allclose(prop.x, step, atol=1e-12)
    np.testing.assert_allclose(prop.velocity_ned_mps, ned_velocity_mps(model, step), atol=1e-12)
    # Straight, level, at trim: 0.2 s covers 0.2 * 42.08 m.
    still = propagate(
        dm, np.zeros((1, 9)), np.zeros((1, 4)), ned_velocity_mps(model, np.zeros((1, 9)))
    )
    assert still.displacement_ned_m[0, 0] == pytest.approx(0.2 * PAPER_TRIM_SPEED_MPS, abs=1e-3)
