"""Flight control: four independent PID loops (paper section 2.2) for a fleet.

Each loop drives the one control a helicopter pilot uses for it:

=========  ===================  ==========================================
loop       control              why
=========  ===================  ==========================================
altitude   collective theta0    main-rotor thrust moves the aircraft up/down
surge u    long. cyclic theta1s tilts the disc fore/aft: pitch trades speed
sway v     lat. cyclic theta1c  rolls the aircraft; holding v = 0 banks it
                                into a turn (g phi balances U_E r), which is
                                what makes turns coordinated
yaw psi    tail rotor theta0T   yaw moment; the heading loop
=========  ===================  ==========================================

Loops are indexed in control order (:class:`simfleet.model.C`: theta0, theta1s,
theta1c, theta0T). Each output is
``direction * clip(kp e + ki integral(e) - kd d(measurement)/dt, +-limit)``: the
derivative acts on the measurement, not the error, so a step in the reference
gives no derivative kick; `direction` carries the sign of the control's effect
in the Puma's tables (e.g. positive theta1s slows the aircraft). Anti-windup is
conditional integration: the integral freezes while the output is saturated
and the error would push it further. Controls are perturbations from trim, rad.

One loop's update is written once, :func:`_pid`; the fleet step calls its
compiled kernel per vehicle and :func:`pid_step` loops it over arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from geometry.compiled import kernel

# Sign of each control's effect on its loop's error, from the Puma's B matrix:
# +theta0 climbs (Z_theta0 < 0), +theta1s decelerates (X, M_theta1s), +theta1c
# rolls right so v grows (L_theta1c > 0), +theta0T yaws left (N_theta0T < 0).
DIRECTION = np.array([1.0, -1.0, 1.0, -1.0])


@dataclass(frozen=True)
class PidGains:
    """Gains of one loop.

    Attributes
    ----------
    kp : float
        Proportional gain, rad of control per unit of error.
    ki : float
        Integral gain, rad per (unit error * s).
    kd : float
        Derivative gain, rad per (unit error / s).
    limit_rad : float
        Output limit, +- rad about the trim control.
    """

    kp: float
    ki: float
    kd: float
    limit_rad: float


@dataclass(frozen=True)
class AutopilotGains:
    """The four loops' gains. Errors: altitude in m, surge and sway in m/s, yaw in rad."""

    altitude: PidGains
    surge: PidGains
    sway: PidGains
    yaw: PidGains

    def in_control_order(self) -> tuple[PidGains, PidGains, PidGains, PidGains]:
        """The loops in the order of the controls they drive (theta0, theta1s, theta1c, theta0T)."""
        return (self.altitude, self.surge, self.sway, self.yaw)


#: Tuned on the 81.8 kt Puma at 5 Hz control, where the gains place every mode
#: of the linearised closed loop (plant, integrators, derivative terms) at a
#: damping ratio of 0.55 or more; the slowest modes are the integrators (time
#: constants 10-25 s). Kept unchanged at the 80 Hz default (not re-placed
#: there; the flown responses, tests/unit/test_flight_control.py, are as good
#: or better). Limits of +-0.05 rad (2.9 deg) keep the controls in the
#: small-perturbation range; a 90 deg turn uses at most about 1.0 deg.
DEFAULT_GAINS = AutopilotGains(
    altitude=PidGains(kp=0.0037, ki=0.00036, kd=0.0066, limit_rad=0.05),
    surge=PidGains(kp=0.0029, ki=0.0002, kd=0.010, limit_rad=0.05),
    sway=PidGains(kp=0.00114, ki=0.00045, kd=0.0143, limit_rad=0.05),
    yaw=PidGains(kp=0.51, ki=0.019, kd=0.45, limit_rad=0.05),
)


@dataclass(frozen=True)
class PackedGains:
    """Gains of a fleet as arrays, one row per vehicle, columns in control order.

    Attributes
    ----------
    kp, ki, kd, limit_rad : ndarray, shape (n, 4)
    """

    kp: NDArray[np.float64]
    ki: NDArray[np.float64]
    kd: NDArray[np.float64]
    limit_rad: NDArray[np.float64]


def pack_gains(per_vehicle: list[AutopilotGains]) -> PackedGains:
    """Stack per-vehicle gains into arrays for :func:`pid_step`."""
    rows = [g.in_control_order() for g in per_vehicle]
    return PackedGains(
        kp=np.array([[p.kp for p in r] for r in rows], dtype=np.float64),
        ki=np.array([[p.ki for p in r] for r in rows], dtype=np.float64),
        kd=np.array([[p.kd for p in r] for r in rows], dtype=np.float64),
        limit_rad=np.array([[p.limit_rad for p in r] for r in rows], dtype=np.float64),
    )


def pid_step(
    gains: PackedGains,
    integral: NDArray[np.float64],
    error: NDArray[np.float64],
    measurement_rate: NDArray[np.float64],
    dt_s: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One update of all four loops for every vehicle.

    Parameters
    ----------
    gains : PackedGains
        Per-vehicle gains, shape (n, 4) each.
    integral : ndarray, shape (n, 4)
        Integral of each loop's error so far.
    error : ndarray, shape (n, 4)
        Reference minus measurement per loop (altitude m, surge m/s, sway m/s, yaw rad).
    measurement_rate : ndarray, shape (n, 4)
        Time derivative of each loop's measured variable (m/s, m/s^2, m/s^2, rad/s).
    dt_s : float
        Control period, seconds.

    Returns
    -------
    controls : ndarray, shape (n, 4)
        Control perturbations from trim, rad, in control order.
    integral : ndarray, shape (n, 4)
        The updated integrals.
    """
    return _pid_rows(
        gains.kp, gains.ki, gains.kd, gains.limit_rad, integral, error, measurement_rate, dt_s
    )


def _pid(
    kp: float,
    ki: float,
    kd: float,
    limit_rad: float,
    direction: float,
    integral: float,
    error: float,
    measurement_rate: float,
    dt_s: float,
) -> tuple[float, float]:
    """One loop: (control, updated integral)."""
    raw = kp * error + ki * integral - kd * measurement_rate
    out = min(max(raw, -limit_rad), limit_rad)
    # Integrate unless saturated and the error would deepen the saturation.
    if not (out != raw and error * raw > 0.0):
        integral = integral + error * dt_s
    return direction * out, integral


pid_kernel = kernel(_pid)


@kernel
def _pid_rows(
    kp: NDArray[np.float64],
    ki: NDArray[np.float64],
    kd: NDArray[np.float64],
    limit_rad: NDArray[np.float64],
    integral: NDArray[np.float64],
    error: NDArray[np.float64],
    measurement_rate: NDArray[np.float64],
    dt_s: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    controls = np.empty(error.shape)
    updated = np.empty(error.shape)
    for i in range(error.shape[0]):
        for k in range(4):
            controls[i, k], updated[i, k] = pid_kernel(
                kp[i, k],
                ki[i, k],
                kd[i, k],
                limit_rad[i, k],
                DIRECTION[k],
                integral[i, k],
                error[i, k],
                measurement_rate[i, k],
                dt_s,
            )
    return controls, updated
