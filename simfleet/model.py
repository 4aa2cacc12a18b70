"""The Puma as a linear 9-state model, its zero-order-hold discretisation and the
Euler transformation from body to Earth axes (paper section 2.1).

Data in, arrays out: nothing here reads files or keeps state. The tables come
from :mod:`simfleet.puma_data` (Padfield, *Helicopter Flight Dynamics*, 2nd ed.,
Appendix 4B.3, HELISIM Puma).

State vector, paper order (perturbations from trim, SI units)::

    x = [u v w p q r phi theta psi]     m/s, m/s, m/s, rad/s x3, rad x3

Input vector (perturbations from the trim controls, rad)::

    c = [theta0 theta1s theta1c theta0T]  collective, longitudinal cyclic,
                                          lateral cyclic, tail-rotor collective

Heading psi does not enter the dynamics (straight and level flight is a trim at
any heading), so psi is the absolute heading, not a small perturbation.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from geometry.compiled import kernel
from simfleet.puma_data import HelisimData, HelisimTable

#: The paper's trim: 81.8 kt (42.08 m/s) straight and level.
PAPER_TRIM_SPEED_KT = 81.8
PAPER_TRIM_SPEED_MPS = 42.08
KNOT_MPS = 1852.0 / 3600.0


class S:
    """Index of each state in the 9-state vector (paper order).

    Plain ints, not an IntEnum: these index arrays in the inner loop, where an
    enum's conversion costs as much as the indexing.
    """

    U = 0
    V = 1
    W = 2
    P = 3
    Q = 4
    R = 5
    PHI = 6
    THETA = 7
    PSI = 8


class C:
    """Index of each control input."""

    THETA0 = 0
    THETA1S = 1
    THETA1C = 2
    THETA0T = 3


# Compiled code cannot read class attributes; it freezes module-level ints.
_U, _V, _W, _PHI, _THETA, _PSI = S.U, S.V, S.W, S.PHI, S.THETA, S.PSI

# Padfield's order [u w q theta v p phi r], as indices into the paper order.
_FROM_PADFIELD = np.array([S.U, S.W, S.Q, S.THETA, S.V, S.P, S.PHI, S.R])


@dataclass(frozen=True)
class LinearModel:
    """Continuous-time small-perturbation model at one trim point.

    Attributes
    ----------
    a : ndarray, shape (9, 9)
        System matrix, paper state order.
    b : ndarray, shape (9, 4)
        Input matrix, per rad of control.
    speed_kt : float
        Airspeed of the tables used, knots.
    trim_speed_mps : float
        Trim airspeed used for the Earth-axes motion, m/s.
    trim_phi_rad, trim_theta_rad : float
        Trim bank and pitch, read back from the kinematic rows of the tables.
    trim_u_mps, trim_w_mps : float
        Trim body velocities U_E and W_E that make the trim flight level.
    """

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    speed_kt: float
    trim_speed_mps: float
    trim_phi_rad: float
    trim_theta_rad: float
    trim_u_mps: float
    trim_w_mps: float

    @property
    def trim_attitude_rad(self) -> NDArray[np.float64]:
        """Trim (phi, theta, psi) to add to the perturbation attitudes; psi is absolute."""
        return np.array([self.trim_phi_rad, self.trim_theta_rad, 0.0])

    @functools.cached_property
    def trim_vector(self) -> NDArray[np.float64]:
        """(U_E, W_E, phi_e, theta_e), what the kernels add to the perturbation states.

        Cached: built once, not on every step.
        """
        return np.array([self.trim_u_mps, self.trim_w_mps, self.trim_phi_rad, self.trim_theta_rad])


def interpolate_table(data: HelisimData, speed_kt: float) -> HelisimTable:
    """Linear interpolation of A and B between the two tabulated speeds around `speed_kt`.

    At 81.8 kt this is the 80 kt table plus 0.09 of the way to the 100 kt one.
    """
    speeds = [t.speed_kt for t in data.tables]
    if not speeds[0] <= speed_kt <= speeds[-1]:
        raise ValueError(f"speed {speed_kt} kt outside the tables ({speeds[0]}..{speeds[-1]} kt)")
    upper = next(i for i, s in enumerate(speeds) if s >= speed_kt)
    hi = data.tables[upper]
    if hi.speed_kt == speed_kt:
        return hi
    lo = data.tables[upper - 1]
    weight = (speed_kt - lo.speed_kt) / (hi.speed_kt - lo.speed_kt)
    return HelisimTable(
        speed_kt=speed_kt,
        a8=(1.0 - weight) * lo.a8 + weight * hi.a8,
        b8=(1.0 - weight) * lo.b8 + weight * hi.b8,
    )


def nine_state_model(table: HelisimTable, trim_speed_mps: float) -> LinearModel:
    """Reorder Padfield's 8-state model into the paper's order and append psi.

    The trim attitudes are not tabulated separately but are inside the
    kinematic rows: ``theta_dot = q cos(phi_e) - r sin(phi_e)`` and
    ``phi_dot = p + (q sin(phi_e) + r cos(phi_e)) tan(theta_e)``. They give the
    new row ``psi_dot = (q sin(phi_e) + r cos(phi_e)) / cos(theta_e)``.

    Parameters
    ----------
    table : HelisimTable
        The 8-state tables at the trim speed.
    trim_speed_mps : float
        Trim airspeed, m/s, split into body U_E and W_E for level flight.
    """
    a = np.zeros((9, 9))
    b = np.zeros((9, 4))
    a[np.ix_(_FROM_PADFIELD, _FROM_PADFIELD)] = table.a8
    b[_FROM_PADFIELD, :] = table.b8
    phi_e = math.atan2(-a[S.THETA, S.R], a[S.THETA, S.Q])
    theta_e = math.atan(a[S.PHI, S.R] / math.cos(phi_e))
    a[S.PSI, S.Q] = math.sin(phi_e) / math.cos(theta_e)
    a[S.PSI, S.R] = math.cos(phi_e) / math.cos(theta_e)
    # Level flight: the Earth-vertical component of (U_E, 0, W_E) is zero.
    w_over_u = math.tan(theta_e) / math.cos(phi_e)
    u_e = trim_speed_mps / math.sqrt(1.0 + w_over_u * w_over_u)
    return LinearModel(
        a=a,
        b=b,
        speed_kt=table.speed_kt,
        trim_speed_mps=trim_speed_mps,
        trim_phi_rad=phi_e,
        trim_theta_rad=theta_e,
        trim_u_mps=u_e,
        trim_w_mps=u_e * w_over_u,
    )


def puma_model(
    data: HelisimData,
    speed_kt: float = PAPER_TRIM_SPEED_KT,
    trim_speed_mps: float = PAPER_TRIM_SPEED_MPS,
) -> LinearModel:
    """The paper's Puma: tables interpolated to `speed_kt`, 9 states, trim speed in m/s.

    The tables are for sea level; the paper flies at 4031 ft with the same
    matrices, and so do we (no density correction).
    """
    return nine_state_model(interpolate_table(data, speed_kt), trim_speed_mps)


@dataclass(frozen=True)
class DiscreteModel:
    """Zero-order-hold discretisation over one simulation step, sampled at physics substeps.

    Three periods: the step (`control_dt_s`, what one fleet step advances), the
    controller period (`control_substeps` of them per step; the controls are
    held over each) and the physics step (`substeps` per step, a whole number
    per controller period).

    Attributes
    ----------
    model : LinearModel
        The continuous model discretised.
    control_dt_s : float
        The simulation step, seconds: the time one fleet step advances.
    substeps : int
        Physics steps per simulation step (the physics step is control_dt_s / substeps).
    control_substeps : int
        Controller updates per simulation step (divides `substeps`).
    ad, bd : ndarray, shapes (9, 9) and (9, 4)
        One physics step: ``x[k+1] = ad @ x[k] + bd @ c``.
    phi_sub, gamma_sub : ndarray, shapes (9, 9*substeps) and (4, 9*substeps)
        Right-multiplying stacks: ``x_row @ phi_sub + c_row @ gamma_sub`` gives the
        states after 1..substeps physics steps side by side (one row-times-matrix per vehicle).
    phi_ctl, gamma_ctl : ndarray, shapes (9, 9*m) and (4, 9*m)
        The first m = substeps / control_substeps of those: one controller period.
    """

    model: LinearModel
    control_dt_s: float
    substeps: int
    control_substeps: int
    ad: NDArray[np.float64]
    bd: NDArray[np.float64]
    phi_sub: NDArray[np.float64]
    gamma_sub: NDArray[np.float64]
    phi_ctl: NDArray[np.float64]
    gamma_ctl: NDArray[np.float64]

    @property
    def physics_dt_s(self) -> float:
        """Physics step, seconds."""
        return self.control_dt_s / self.substeps

    @property
    def controller_dt_s(self) -> float:
        """Controller period, seconds: sensing, guidance, avoidance and the PID loops."""
        return self.control_dt_s / self.control_substeps


def discretise(
    model: LinearModel, control_dt_s: float, substeps: int, control_substeps: int | None = None
) -> DiscreteModel:
    """Zero-order-hold discretisation at the physics step.

    `control_dt_s` is the simulation step, `substeps` the physics steps in it
    and `control_substeps` the controller updates in it (default: one per
    physics step). ZOH is exact for a linear plant whose inputs are held
    between control updates, so the physics step only sets how finely the
    (nonlinear) Earth axes motion is integrated. The discrete pair is the matrix
    exponential of the augmented system, ``expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]``,
    as python-control's ``c2d`` computes it (the tests check the two agree); importing
    python-control took 4.6 s of each `simfleet up`'s start.
    """
    control_substeps = substeps if control_substeps is None else control_substeps
    if control_substeps < 1 or substeps % control_substeps:
        raise ValueError(f"{control_substeps} controller updates do not divide {substeps} substeps")
    per_control = substeps // control_substeps
    physics_dt_s = control_dt_s / substeps
    augmented = np.zeros((13, 13))
    augmented[:9, :9], augmented[:9, 9:] = model.a, model.b
    exact = expm(augmented * physics_dt_s)
    ad = np.ascontiguousarray(exact[:9, :9], dtype=np.float64)
    bd = np.ascontiguousarray(exact[:9, 9:], dtype=np.float64)
    phis, gammas = [], []
    phi_k, gamma_k = np.eye(9), np.zeros((9, 4))
    for _ in range(substeps):
        phi_k, gamma_k = ad @ phi_k, ad @ gamma_k + bd
        phis.append(phi_k.T)
        gammas.append(gamma_k.T)
    phi_sub, gamma_sub = np.hstack(phis), np.hstack(gammas)
    return DiscreteModel(
        model=model,
        control_dt_s=control_dt_s,
        substeps=substeps,
        control_substeps=control_substeps,
        ad=ad,
        bd=bd,
        phi_sub=phi_sub,
        gamma_sub=gamma_sub,
        phi_ctl=np.ascontiguousarray(phi_sub[:, : 9 * per_control]),
        gamma_ctl=np.ascontiguousarray(gamma_sub[:, : 9 * per_control]),
    )


def _ned_velocity(
    u_mps: float,
    v_mps: float,
    w_mps: float,
    phi_rad: float,
    theta_rad: float,
    psi_rad: float,
) -> tuple[float, float, float]:
    """Rotate total body velocity (u, v, w) by bank, pitch, heading: (north, east, down)."""
    c_phi, s_phi = math.cos(phi_rad), math.sin(phi_rad)
    c_theta, s_theta = math.cos(theta_rad), math.sin(theta_rad)
    c_psi, s_psi = math.cos(psi_rad), math.sin(psi_rad)
    lateral = v_mps * c_phi - w_mps * s_phi  # level-frame sideways
    vertical = v_mps * s_phi + w_mps * c_phi  # body-down after un-banking
    forward = u_mps * c_theta + vertical * s_theta
    down = vertical * c_theta - u_mps * s_theta
    return forward * c_psi - lateral * s_psi, forward * s_psi + lateral * c_psi, down


_ned_velocity_kernel = kernel(_ned_velocity)


@kernel
def _ned_velocity_row(
    x: NDArray[np.float64], trim: NDArray[np.float64]
) -> tuple[float, float, float]:
    """Euler transformation of one 9-state row; `trim` is :attr:`LinearModel.trim_vector`."""
    return _ned_velocity_kernel(
        x[_U] + trim[0],
        x[_V],
        x[_W] + trim[1],
        x[_PHI] + trim[2],
        x[_THETA] + trim[3],
        x[_PSI],
    )


@kernel
def _ned_velocity_rows(x: NDArray[np.float64], trim: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.empty((x.shape[0], 3))
    for i in range(x.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _ned_velocity_row(x[i], trim)
    return out


def ned_velocity_mps(model: LinearModel, x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Euler transformation: body velocity (trim plus perturbation) to Earth axes.

    Parameters
    ----------
    model : LinearModel
        Supplies the trim velocities and attitudes.
    x : ndarray, shape (..., 9)
        Perturbation states.

    Returns
    -------
    ndarray, shape (..., 3)
        Ground velocity north, east, down, m/s (still air).
    """
    rows = np.ascontiguousarray(np.reshape(x, (-1, 9)), dtype=np.float64)
    out: NDArray[np.float64] = _ned_velocity_rows(rows, model.trim_vector)
    return out.reshape((*np.shape(x)[:-1], 3))


@dataclass(frozen=True)
class Propagation:
    """Result of holding the controls over one simulation step (``control_dt_s``).

    Attributes
    ----------
    x : ndarray, shape (n, 9)
        States at the end of the period.
    displacement_ned_m : ndarray, shape (n, 3)
        North/east/down displacement over the period, metres.
    velocity_ned_mps : ndarray, shape (n, 3)
        Ground velocity at the end of the period, m/s.
    """

    x: NDArray[np.float64]
    displacement_ned_m: NDArray[np.float64]
    velocity_ned_mps: NDArray[np.float64]


def propagate(
    dm: DiscreteModel,
    x: NDArray[np.float64],
    controls: NDArray[np.float64],
    velocity_ned_mps: NDArray[np.float64],
) -> Propagation:
    """Advance a fleet by one simulation step with the controls held (zero-order hold).

    Each physics substep's state comes straight from the period's start through
    the stacked matrices (no rounding builds up from substep to substep);
    position integrates the Euler-transformed velocity by the trapezoidal rule
    over the substeps.

    Parameters
    ----------
    dm : DiscreteModel
        The discretised model.
    x : ndarray, shape (n, 9)
        States at the start of the period.
    controls : ndarray, shape (n, 4)
        Control perturbations held over the period, rad.
    velocity_ned_mps : ndarray, shape (n, 3)
        Ground velocity at the start (``ned_velocity_mps(dm.model, x)``), passed in
        because the caller has it from the previous period.
    """
    x_end, displacement, velocity = _propagate_rows(
        np.ascontiguousarray(x, dtype=np.float64),
        np.ascontiguousarray(controls, dtype=np.float64),
        np.ascontiguousarray(velocity_ned_mps, dtype=np.float64),
        dm.phi_sub,
        dm.gamma_sub,
        dm.physics_dt_s,
        dm.model.trim_vector,
    )
    return Propagation(x=x_end, displacement_ned_m=displacement, velocity_ned_mps=velocity)


@kernel
def _propagate_one(
    x: NDArray[np.float64],
    controls: NDArray[np.float64],
    velocity_ned_mps: NDArray[np.float64],
    phi_sub: NDArray[np.float64],
    gamma_sub: NDArray[np.float64],
    physics_dt_s: float,
    trim: NDArray[np.float64],
    x_out: NDArray[np.float64],
    displacement_out: NDArray[np.float64],
    velocity_out: NDArray[np.float64],
) -> None:
    """:func:`propagate` for one vehicle, writing into the three output rows.

    `x_out` must not be `x` (every substep starts from `x`); `velocity_out` may
    be `velocity_ned_mps`.
    """
    substeps = phi_sub.shape[1] // 9
    # Trapezoidal rule: h (v_0 / 2 + v_1 + ... + v_{S-1} + v_S / 2).
    total_n = 0.5 * velocity_ned_mps[0]
    total_e = 0.5 * velocity_ned_mps[1]
    total_d = 0.5 * velocity_ned_mps[2]
    v_n = v_e = v_d = 0.0
    for k in range(substeps):
        for j in range(9):
            col = 9 * k + j
            acc = 0.0
            for i in range(9):
                acc += x[i] * phi_sub[i, col]
            for i in range(4):
                acc += controls[i] * gamma_sub[i, col]
            x_out[j] = acc
        v_n, v_e, v_d = _ned_velocity_row(x_out, trim)
        weight = 0.5 if k == substeps - 1 else 1.0
        total_n += weight * v_n
        total_e += weight * v_e
        total_d += weight * v_d
    displacement_out[0] = physics_dt_s * total_n
    displacement_out[1] = physics_dt_s * total_e
    displacement_out[2] = physics_dt_s * total_d
    velocity_out[0], velocity_out[1], velocity_out[2] = v_n, v_e, v_d


@kernel
def _propagate_rows(
    x: NDArray[np.float64],
    controls: NDArray[np.float64],
    velocity_ned_mps: NDArray[np.float64],
    phi_sub: NDArray[np.float64],
    gamma_sub: NDArray[np.float64],
    physics_dt_s: float,
    trim: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`_propagate_one` for every row; returns (x, displacement, velocity)."""
    n = x.shape[0]
    x_out = np.empty((n, 9))
    displacement = np.empty((n, 3))
    velocity = np.empty((n, 3))
    for i in range(n):
        _propagate_one(
            x[i],
            controls[i],
            velocity_ned_mps[i],
            phi_sub,
            gamma_sub,
            physics_dt_s,
            trim,
            x_out[i],
            displacement[i],
            velocity[i],
        )
    return x_out, displacement, velocity
