"""Fixed-step, deterministic simulation of a fleet of Pumas in one world.

Three periods: the step (``control_dt_s``, 0.2 s, what :meth:`Fleet.step`
advances: waypoint-reached tests, route changes, turbulence, telemetry), the
controller period (``control_substeps`` per step, 80 Hz by default: sensing,
guidance, avoidance, the PID loops; controls then held) and the physics step
(a whole number per controller period, one by default; see
:class:`simfleet.model.DiscreteModel`). There is no wall clock: time advances
only by :meth:`Fleet.step`.

The core is :func:`fly`: one step, every controller period of it (control
update then physics) for every vehicle in one compiled loop calling the
scalar laws of the other modules (:mod:`geometry.compiled`), so a step costs the
Python around one kernel call whatever the controller rate.
:func:`control_update` and :func:`advance` are one controller period's two
halves (the same kernel), for tests against continuous-time integrations.
The :class:`Fleet` around them keeps each vehicle's route (replaceable at run
time, as the MAVLink mission protocol will need), its run-time
configuration, and turns state into telemetry snapshots. Vehicles are
indexed from 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from geometry.angles import wrap_pi, wrap_pi_one
from geometry.compiled import kernel
from simfleet.avoidance import AVOIDANCE_OFFSET_RAD, avoidance_kernel
from simfleet.flight_control import (
    DEFAULT_GAINS,
    DIRECTION,
    AutopilotGains,
    PackedGains,
    pack_gains,
    pid_kernel,
)
from simfleet.guidance import (
    TURN_RADIUS_MARGIN,
    HeadingFilter,
    Waypoint,
    orbit_kernel,
    reachable_los_kernel,
    smooth_kernel,
    within_acceptance,
)
from simfleet.model import (
    DiscreteModel,
    S,
    _ned_velocity_kernel,
    _propagate_rows,
    ned_velocity_mps,
)
from simfleet.sensors import (
    BEAM_HALF_HEIGHT_M,
    VEHICLE_RADIUS_M,
    NoisyPrimarySensor,
    ProximityReading,
    proximity_kernel,
    scan_fitness,
)
from simfleet.world import World

# Compiled code freezes module-level ints, not class attributes.
_U, _V, _W, _PHI, _THETA, _PSI = S.U, S.V, S.W, S.PHI, S.THETA, S.PSI

#: Simulation step, seconds: what one :meth:`Fleet.step` advances (5 Hz).
DEFAULT_CONTROL_DT_S = 0.2
#: Physics steps per simulation step: the motion is integrated at 80 Hz.
DEFAULT_PHYSICS_SUBSTEPS = 16
#: Controller updates per simulation step (sensing, guidance, avoidance, the PID
#: loops): 80 Hz, one per physics step, the default of
#: :func:`simfleet.model.discretise`. Fine enough for the closed loop to stay
#: within 0.75 m of its continuous-time integration over a 90 deg turn (1 m is
#: crossed at about 62 Hz); 100 Hz would be 0.60 m at a fifth more cost.
DEFAULT_CONTROL_SUBSTEPS = DEFAULT_PHYSICS_SUBSTEPS


@dataclass(frozen=True)
class VehicleConfig:
    """Run-time settings of one vehicle (what a ground station may change).

    Attributes
    ----------
    gains : AutopilotGains
        The four PID loops.
    acceptance_radius_m : float
        Default waypoint acceptance radius, metres (a waypoint may carry its own).
    proximity_range_m : float
        Range of both proximity sensors, metres.
    scan_radius_m : float
        Radius of the primary sensor's scan circle, metres.
    avoidance_enabled : bool
        Whether proximity alerts offset the heading command.
    heading_filter : HeadingFilter
        Smoothing of the heading command.
    orbit_radius_m : float
        Radius of the loiter circle flown with no route left, metres.
    climb_rate_mps : float
        Vertical speed at which the altitude reference moves to a new
        waypoint altitude, m/s (ArduPilot's WPNAV_SPEED_UP/DN): a change of a
        few hundred metres is flown as a steady climb or descent, not a step
        (0.5-3 m/s, :data:`simfleet.vehicle.CLIMB_RATE_RANGE_MPS`; a 100 m step
        drives the altitude loop far past the small perturbations the linear
        model means).
    """

    gains: AutopilotGains = DEFAULT_GAINS
    acceptance_radius_m: float = 200.0
    proximity_range_m: float = 300.0
    scan_radius_m: float = 250.0
    avoidance_enabled: bool = True
    heading_filter: HeadingFilter = field(default_factory=HeadingFilter)
    orbit_radius_m: float = 800.0
    climb_rate_mps: float = 2.5


@dataclass(frozen=True)
class PackedConfig:
    """A fleet's :class:`VehicleConfig` as arrays, one element (or row) per vehicle."""

    gains: PackedGains
    proximity_range_m: NDArray[np.float64]
    scan_radius_m: NDArray[np.float64]
    avoidance_enabled: NDArray[np.bool_]
    filter_gain: NDArray[np.float64]
    filter_max_step_rad: NDArray[np.float64]
    filter_avoidance_max_step_rad: NDArray[np.float64]
    orbit_radius_m: NDArray[np.float64]
    climb_step_m: NDArray[np.float64]


def pack_config(configs: Sequence[VehicleConfig], control_dt_s: float) -> PackedConfig:
    """Stack per-vehicle configurations for the compiled core at a controller period (s)."""

    def column(name: str) -> NDArray[np.float64]:
        return np.array([getattr(c, name) for c in configs], dtype=np.float64)

    return PackedConfig(
        gains=pack_gains([c.gains for c in configs]),
        proximity_range_m=column("proximity_range_m"),
        scan_radius_m=column("scan_radius_m"),
        avoidance_enabled=np.array([c.avoidance_enabled for c in configs], dtype=bool),
        filter_gain=np.array([c.heading_filter.per_step(control_dt_s)[0] for c in configs]),
        filter_max_step_rad=np.array([c.heading_filter.per_step(control_dt_s)[1] for c in configs]),
        filter_avoidance_max_step_rad=np.array(
            [c.heading_filter.avoidance_rate_limit_radps * control_dt_s for c in configs]
        ),
        orbit_radius_m=column("orbit_radius_m"),
        climb_step_m=column("climb_rate_mps") * control_dt_s,
    )


@dataclass(frozen=True)
class Steering:
    """What each vehicle is steering for, arrays of shape (n,).

    Attributes
    ----------
    north_m, east_m : ndarray
        The current waypoint, or the orbit centre where `orbiting`.
    altitude_m : ndarray
        Altitude to hold, metres above the origin.
    orbiting : ndarray of bool
        True where the vehicle circles (north_m, east_m) instead of flying to it.
    """

    north_m: NDArray[np.float64]
    east_m: NDArray[np.float64]
    altitude_m: NDArray[np.float64]
    orbiting: NDArray[np.bool_]


@dataclass(frozen=True)
class FleetState:
    """Everything that evolves, arrays with one row per vehicle.

    Attributes
    ----------
    time_s : float
        Simulation time, seconds.
    x : ndarray, shape (n, 9)
        Model perturbation states (:class:`simfleet.model.S`).
    position_ned_m, velocity_ned_mps : ndarray, shape (n, 3)
        Position (metres from the origin) and ground velocity (m/s), north/east/down.
    controls : ndarray, shape (n, 4)
        Controls held over the last period, rad from trim.
    integral : ndarray, shape (n, 4)
        PID integrators.
    heading_command_rad : ndarray, shape (n,)
        The smoothed heading command.
    heading_offset_rad : ndarray, shape (n,)
        Avoidance offset in force (+-pi/2 while avoiding, also while the
        avoidance heading is held after the sensors clear; 0 otherwise).
    proximity : ProximityReading
        The last proximity-sensor reading.
    avoidance_hold_m : ndarray, shape (n,)
        Distance still to fly on the avoidance heading once the sensors are
        clear, metres (:func:`simfleet.avoidance.avoidance_step`).
    altitude_reference_m : ndarray, shape (n,)
        The altitude loop's reference, metres above the origin: it moves to
        the steering altitude at most ``climb_rate_mps`` per second.
    """

    time_s: float
    x: NDArray[np.float64]
    position_ned_m: NDArray[np.float64]
    velocity_ned_mps: NDArray[np.float64]
    controls: NDArray[np.float64]
    integral: NDArray[np.float64]
    heading_command_rad: NDArray[np.float64]
    heading_offset_rad: NDArray[np.float64]
    proximity: ProximityReading
    avoidance_hold_m: NDArray[np.float64]
    altitude_reference_m: NDArray[np.float64]


def trimmed_state(
    dm: DiscreteModel,
    north_m: NDArray[np.float64],
    east_m: NDArray[np.float64],
    altitude_m: NDArray[np.float64],
    psi_rad: NDArray[np.float64],
) -> FleetState:
    """Vehicles in trimmed straight and level flight at the given poses, time 0."""
    n = north_m.shape[0]
    x = np.zeros((n, 9))
    x[:, S.PSI] = psi_rad
    return FleetState(
        time_s=0.0,
        x=x,
        position_ned_m=np.column_stack((north_m, east_m, -altitude_m)).astype(np.float64),
        velocity_ned_mps=ned_velocity_mps(dm.model, x),
        controls=np.zeros((n, 4)),
        integral=np.zeros((n, 4)),
        heading_command_rad=np.array(psi_rad, dtype=np.float64),
        heading_offset_rad=np.zeros(n),
        proximity=ProximityReading.unread(n),
        avoidance_hold_m=np.zeros(n),
        altitude_reference_m=np.array(altitude_m, dtype=np.float64),
    )


def control_update(
    dm: DiscreteModel,
    config: PackedConfig,
    world: World,
    state: FleetState,
    steering: Steering,
) -> FleetState:
    """Sense, guide, avoid and run the PID loops at ``state.time_s`` (one controller update).

    Returns the state with new controls, integrators, heading command,
    offset and proximity reading; the physics is untouched (that is
    :func:`advance`). `config` is packed at ``dm.controller_dt_s``. Pure: same
    inputs, same outputs. :func:`fly` is ``dm.control_substeps`` of these,
    each followed by :func:`advance`, in one compiled call.
    """
    out, any_alert = _run_rows(
        dm, config, world, state, steering, state.x, state.position_ned_m,
        state.velocity_ned_mps, substeps=1, integrate=False,
    )  # fmt: skip
    controls, integral, heading, offset, hold, port, starboard, reference = out
    reading = ProximityReading(port, starboard, any_alert)
    return FleetState(
        time_s=state.time_s,
        x=state.x,
        position_ned_m=state.position_ned_m,
        velocity_ned_mps=state.velocity_ned_mps,
        controls=controls,
        integral=integral,
        heading_command_rad=heading,
        heading_offset_rad=offset,
        proximity=reading,
        avoidance_hold_m=hold,
        altitude_reference_m=reference,
    )


def _run_rows(
    dm: DiscreteModel,
    config: PackedConfig,
    world: World,
    state: FleetState,
    steering: Steering,
    x: NDArray[np.float64],
    position_ned_m: NDArray[np.float64],
    velocity_ned_mps: NDArray[np.float64],
    *,
    substeps: int,
    integrate: bool,
) -> tuple[tuple[NDArray[np.float64], ...], bool]:
    """The compiled fleet loop: `substeps` controller periods, with physics if `integrate`.

    `x`, `position_ned_m` and `velocity_ned_mps` are advanced in place when
    integrating; returns the new control state (controls, integral, heading,
    offset, hold, port, starboard, altitude reference) and whether any sensor
    alerted.
    """
    obstacles = world.obstacles
    out = _copy_control_state(state)
    gains = config.gains
    model = dm.model
    any_alert = _fly_rows(
        x,
        position_ned_m,
        velocity_ned_mps,
        *out,
        steering.north_m,
        steering.east_m,
        steering.altitude_m,
        steering.orbiting,
        gains.kp,
        gains.ki,
        gains.kd,
        gains.limit_rad,
        config.proximity_range_m,
        config.avoidance_enabled,
        config.filter_gain,
        config.filter_max_step_rad,
        config.filter_avoidance_max_step_rad,
        config.orbit_radius_m,
        config.climb_step_m,
        obstacles.north_m,
        obstacles.east_m,
        obstacles.velocity_north_mps,
        obstacles.velocity_east_mps,
        obstacles.radius_m,
        model.a,
        model.b,
        dm.phi_ctl,
        dm.gamma_ctl,
        dm.physics_dt_s,
        model.trim_vector,
        state.time_s,
        dm.controller_dt_s,
        substeps,
        integrate,
    )
    return out, any_alert


def _copy_control_state(
    state: FleetState,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
]:
    """Fresh copies of what a control update changes (the kernels update them in place)."""
    return (
        state.controls.copy(),
        state.integral.copy(),
        state.heading_command_rad.copy(),
        state.heading_offset_rad.copy(),
        state.avoidance_hold_m.copy(),
        state.proximity.port_range_m.copy(),
        state.proximity.starboard_range_m.copy(),
        state.altitude_reference_m.copy(),
    )


@kernel
def _fly_rows(
    x: NDArray[np.float64],
    position_ned_m: NDArray[np.float64],
    velocity_ned_mps: NDArray[np.float64],
    controls: NDArray[np.float64],
    integral: NDArray[np.float64],
    heading_command_rad: NDArray[np.float64],
    heading_offset_rad: NDArray[np.float64],
    avoidance_hold_m: NDArray[np.float64],
    port_range_m: NDArray[np.float64],
    starboard_range_m: NDArray[np.float64],
    altitude_reference_m: NDArray[np.float64],
    target_north_m: NDArray[np.float64],
    target_east_m: NDArray[np.float64],
    target_altitude_m: NDArray[np.float64],
    orbiting: NDArray[np.bool_],
    kp: NDArray[np.float64],
    ki: NDArray[np.float64],
    kd: NDArray[np.float64],
    limit_rad: NDArray[np.float64],
    proximity_range_m: NDArray[np.float64],
    avoidance_enabled: NDArray[np.bool_],
    filter_gain: NDArray[np.float64],
    filter_max_step_rad: NDArray[np.float64],
    filter_avoidance_max_step_rad: NDArray[np.float64],
    orbit_radius_m: NDArray[np.float64],
    climb_step_m: NDArray[np.float64],
    obstacle_north_m: NDArray[np.float64],
    obstacle_east_m: NDArray[np.float64],
    obstacle_velocity_north_mps: NDArray[np.float64],
    obstacle_velocity_east_mps: NDArray[np.float64],
    obstacle_radius_m: NDArray[np.float64],
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    phi_ctl: NDArray[np.float64],
    gamma_ctl: NDArray[np.float64],
    physics_dt_s: float,
    trim: NDArray[np.float64],
    time_s: float,
    control_dt_s: float,
    periods: int,
    physics: bool,
) -> bool:
    """:func:`fly` in place: per vehicle, `periods` times a control update then the physics.

    With `physics` False, only the control updates (:func:`control_update`,
    one period). One body, not a kernel called per vehicle and period: such a
    call passes every array as a reference-counted structure, which cost more
    than the arithmetic.

    Avoidance (:mod:`simfleet.avoidance`): while an alert is active the
    command is the current heading +-90 deg, so the turn is always away from
    the obstacle (from a turn, line of sight +-90 deg may lie on the
    obstacle's side), flown at the higher avoidance turn-rate limit; when an
    alert starts with the smoothed command on the other side of the nose
    (the vehicle was turning toward the obstacle), the smoothed command
    restarts from the nose. After the sensors clear the smoothed command is
    held for the hold distance, then line of sight resumes.

    The altitude loop holds a reference that moves to the target altitude
    by at most `climb_step_m` per period (the climb-rate limit), so a new
    waypoint altitude is flown as a steady climb or descent, not a step.

    Every array argument up to `altitude_reference_m` is updated in place. The
    obstacles' centres are taken at each controller update's time, as
    :meth:`simfleet.world.Obstacles.centres_at` gives them; the other
    vehicles, which the sensors see too, where their position and velocity at
    the step's start put them (at most one step, 0.2 s, of extrapolation),
    when within the beam's half height of the vehicle's altitude.
    Returns whether a sensor alerts at the last update.
    """
    n_obstacles = obstacle_radius_m.shape[0]
    n_vehicles = x.shape[0]
    # Circles in view: the obstacles first, then (per vehicle, below) its neighbours.
    radius = np.full(n_obstacles + n_vehicles, VEHICLE_RADIUS_M)
    radius[:n_obstacles] = obstacle_radius_m
    centre_n = np.empty((periods, n_obstacles + n_vehicles))
    centre_e = np.empty((periods, n_obstacles + n_vehicles))
    for k in range(periods):
        t = time_s + k * control_dt_s
        for j in range(n_obstacles):
            centre_n[k, j] = obstacle_north_m[j] + obstacle_velocity_north_mps[j] * t
            centre_e[k, j] = obstacle_east_m[j] + obstacle_velocity_east_mps[j] * t
    # The sensors also see the other vehicles, moving at their velocity from the
    # step's start: the same for all whatever order they are flown in below, so
    # taken before any of them moves.
    start_n = position_ned_m[:, 0].copy()
    start_e = position_ned_m[:, 1].copy()
    start_d = position_ned_m[:, 2].copy()
    start_vn = velocity_ned_mps[:, 0].copy()
    start_ve = velocity_ned_mps[:, 1].copy()
    speed = np.sqrt(start_vn * start_vn + start_ve * start_ve)
    step_s = periods * control_dt_s
    neighbours = np.empty(n_vehicles, np.int64)
    # Vehicles in order of position along the axis they spread most on, so each
    # looks only at those near it along that axis.
    along = start_n if _sweep_axis(start_n, start_e) == 0 else start_e
    order = np.argsort(along)
    rank = np.empty(n_vehicles, np.int64)
    for slot in range(n_vehicles):
        rank[order[slot]] = slot
    window_m = 0.0
    for j in range(n_vehicles):
        window_m = max(window_m, proximity_range_m[j])
    window_m += VEHICLE_RADIUS_M + 2.0 * (speed.max() if n_vehicles else 0.0) * step_s
    error = np.empty(4)
    rate = np.empty(4)
    x_next = np.empty(9)
    substeps = phi_ctl.shape[1] // 9
    any_alert = False
    for i in range(x.shape[0]):
        alert = False
        # The circles vehicle i may see in this step: the obstacles, and the vehicles
        # that can come within range of it by the step's end (a fleet of a thousand
        # then costs a pass over the pairs per step, not per controller period).
        count = 0
        for direction in (-1, 1):
            slot = rank[i] + direction
            while 0 <= slot < n_vehicles and abs(along[order[slot]] - along[i]) <= window_m:
                j = order[slot]
                slot += direction
                reach = proximity_range_m[i] + VEHICLE_RADIUS_M + (speed[i] + speed[j]) * step_s
                d_north, d_east = start_n[j] - start_n[i], start_e[j] - start_e[i]
                in_beam = abs(start_d[j] - start_d[i]) <= BEAM_HALF_HEIGHT_M
                if in_beam and d_north * d_north + d_east * d_east <= reach * reach:
                    neighbours[count] = j
                    count += 1
        n_circles = n_obstacles + count
        for k in range(periods):
            lead_s = k * control_dt_s
            for c in range(count):
                j = neighbours[c]
                centre_n[k, n_obstacles + c] = start_n[j] + start_vn[j] * lead_s
                centre_e[k, n_obstacles + c] = start_e[j] + start_ve[j] * lead_s
        for k in range(periods):
            north, east, psi = position_ned_m[i, 0], position_ned_m[i, 1], x[i, _PSI]
            v_north, v_east = velocity_ned_mps[i, 0], velocity_ned_mps[i, 1]
            speed_mps = math.sqrt(v_north * v_north + v_east * v_east)
            near = False
            # The sensor's own first test, here: with nothing in reach (most
            # periods) the call with its arrays is skipped.
            for j in range(n_circles):
                d_north, d_east = centre_n[k, j] - north, centre_e[k, j] - east
                reach = proximity_range_m[i] + radius[j]
                near |= d_north * d_north + d_east * d_east <= reach * reach
            previous_port, previous_starboard = port_range_m[i], starboard_range_m[i]
            port_range_m[i], starboard_range_m[i] = math.inf, math.inf
            if near:
                port_range_m[i], starboard_range_m[i] = proximity_kernel(
                    north,
                    east,
                    psi,
                    centre_n[k, :n_circles],
                    centre_e[k, :n_circles],
                    radius[:n_circles],
                    proximity_range_m[i],
                )
            port, starboard = port_range_m[i], starboard_range_m[i]
            alert = min(port, starboard) < math.inf
            was = 0.0 if heading_offset_rad[i] == 0.0 else math.copysign(1.0, heading_offset_rad[i])
            side, hold = 0.0, 0.0
            if avoidance_enabled[i]:
                side, hold = avoidance_kernel(
                    was,
                    avoidance_hold_m[i],
                    port,
                    starboard,
                    previous_port,
                    previous_starboard,
                    control_dt_s,
                    speed_mps * control_dt_s,
                )
            avoidance_hold_m[i] = hold
            offset = side * AVOIDANCE_OFFSET_RAD
            heading_offset_rad[i] = offset
            filtered = heading_command_rad[i]
            max_step = filter_max_step_rad[i]
            if side != 0.0 and alert:
                if side != was and side * wrap_pi_one(filtered - psi) < 0.0:
                    filtered = psi
                command = psi + offset
                max_step = filter_avoidance_max_step_rad[i]
            elif side != 0.0:
                command = filtered
            elif orbiting[i]:
                # The filter lags a steady turn by control_dt_s / gain seconds.
                command = orbit_kernel(
                    north,
                    east,
                    target_north_m[i],
                    target_east_m[i],
                    orbit_radius_m[i],
                    speed_mps * control_dt_s / filter_gain[i],
                )
            else:
                rate_limit_radps = filter_max_step_rad[i] / control_dt_s
                command = reachable_los_kernel(
                    north,
                    east,
                    psi,
                    target_north_m[i],
                    target_east_m[i],
                    TURN_RADIUS_MARGIN * speed_mps / rate_limit_radps,
                )
            heading = smooth_kernel(filtered, command, filter_gain[i], max_step)
            heading_command_rad[i] = heading
            reference = altitude_reference_m[i]
            climb = target_altitude_m[i] - reference
            reference += max(-climb_step_m[i], min(climb_step_m[i], climb))
            altitude_reference_m[i] = reference
            error[0] = reference + position_ned_m[i, 2]
            error[1] = -x[i, _U]
            error[2] = -x[i, _V]
            error[3] = wrap_pi_one(heading - psi)
            # Rates for the derivative terms, as the IMU and air data would give them:
            # rows u, v and psi of x_dot = A x + B c with the controls held so far.
            rate[0] = -velocity_ned_mps[i, 2]
            for loop, row in enumerate((_U, _V, _PSI)):
                acc = 0.0
                for j in range(9):
                    acc += a[row, j] * x[i, j]
                for m in range(4):
                    acc += b[row, m] * controls[i, m]
                rate[loop + 1] = acc
            for loop in range(4):
                controls[i, loop], integral[i, loop] = pid_kernel(
                    kp[i, loop],
                    ki[i, loop],
                    kd[i, loop],
                    limit_rad[i, loop],
                    DIRECTION[loop],
                    integral[i, loop],
                    error[loop],
                    rate[loop],
                    control_dt_s,
                )
            if not physics:
                continue
            # simfleet.model.propagate over one controller period, written out
            # here (a call with arrays costs more than these products).
            total_n = 0.5 * velocity_ned_mps[i, 0]
            total_e = 0.5 * velocity_ned_mps[i, 1]
            total_d = 0.5 * velocity_ned_mps[i, 2]
            v_n = v_e = v_d = 0.0
            for sub in range(substeps):
                for j in range(9):
                    col = 9 * sub + j
                    acc = 0.0
                    for m in range(9):
                        acc += x[i, m] * phi_ctl[m, col]
                    for m in range(4):
                        acc += controls[i, m] * gamma_ctl[m, col]
                    x_next[j] = acc
                v_n, v_e, v_d = _ned_velocity_kernel(
                    x_next[_U] + trim[0],
                    x_next[_V],
                    x_next[_W] + trim[1],
                    x_next[_PHI] + trim[2],
                    x_next[_THETA] + trim[3],
                    x_next[_PSI],
                )
                weight = 0.5 if sub == substeps - 1 else 1.0
                total_n += weight * v_n
                total_e += weight * v_e
                total_d += weight * v_d
            for j in range(9):
                x[i, j] = x_next[j]
            position_ned_m[i, 0] += physics_dt_s * total_n
            position_ned_m[i, 1] += physics_dt_s * total_e
            position_ned_m[i, 2] += physics_dt_s * total_d
            velocity_ned_mps[i, 0], velocity_ned_mps[i, 1], velocity_ned_mps[i, 2] = v_n, v_e, v_d
        any_alert |= alert
    return any_alert


def advance(
    dm: DiscreteModel, state: FleetState, gust_mps: NDArray[np.float64] | None = None
) -> FleetState:
    """Fly one controller period (``dm.controller_dt_s``) with ``state.controls`` held.

    `gust_mps`, shape (n, 3), is a random body-velocity disturbance (u, v, w)
    applied at the end of the period, m/s; None for still air.
    """
    x, displacement, velocity = _propagate_rows(
        state.x,
        state.controls,
        state.velocity_ned_mps,
        dm.phi_ctl,
        dm.gamma_ctl,
        dm.physics_dt_s,
        dm.model.trim_vector,
    )
    if gust_mps is not None:
        x[:, S.U : S.W + 1] += gust_mps
    return FleetState(
        time_s=state.time_s + dm.controller_dt_s,
        x=x,
        position_ned_m=state.position_ned_m + displacement,
        velocity_ned_mps=velocity,
        controls=state.controls,
        integral=state.integral,
        heading_command_rad=state.heading_command_rad,
        heading_offset_rad=state.heading_offset_rad,
        proximity=state.proximity,
        avoidance_hold_m=state.avoidance_hold_m,
        altitude_reference_m=state.altitude_reference_m,
    )


def fly(
    dm: DiscreteModel,
    config: PackedConfig,
    world: World,
    state: FleetState,
    steering: Steering,
    gust_mps: NDArray[np.float64] | None = None,
) -> FleetState:
    """One simulation step (``dm.control_dt_s``): ``dm.control_substeps`` controller periods.

    Each period is :func:`control_update` then :func:`advance` (sensing,
    guidance, avoidance, PID loops, physics), all of them in one compiled
    call; the steering is held over the step. `config` is packed at
    ``dm.controller_dt_s``. `gust_mps`, shape (n, 3), is added to the body
    velocity at the end of the step. Pure: same inputs, same outputs.
    """
    x = state.x.copy()
    position = state.position_ned_m.copy()
    velocity = state.velocity_ned_mps.copy()
    out, any_alert = _run_rows(
        dm, config, world, state, steering, x, position, velocity,
        substeps=dm.control_substeps, integrate=True,
    )  # fmt: skip
    if gust_mps is not None:
        x[:, S.U : S.W + 1] += gust_mps
    controls, integral, heading, offset, hold, port, starboard, reference = out
    reading = ProximityReading(port, starboard, any_alert)
    return FleetState(
        time_s=state.time_s + dm.control_dt_s,
        x=x,
        position_ned_m=position,
        velocity_ned_mps=velocity,
        controls=controls,
        integral=integral,
        heading_command_rad=heading,
        heading_offset_rad=offset,
        proximity=reading,
        avoidance_hold_m=hold,
        altitude_reference_m=reference,
    )


@kernel
def _sweep_axis(north_m: NDArray[np.float64], east_m: NDArray[np.float64]) -> int:
    """0 (north) or 1 (east): the axis the positions spread most on, to sweep pairs along."""
    if not north_m.shape[0]:
        return 0
    return 0 if north_m.max() - north_m.min() >= east_m.max() - east_m.min() else 1


@kernel
def _closest_pair(
    before_m: NDArray[np.float64], after_m: NDArray[np.float64], bound_m: float
) -> tuple[float, int, int, float]:
    """Closest 3-D approach of two vehicles over one step, if under `bound_m`:
    (distance_m, i, j, fraction).

    Each vehicle is taken to move in a straight line from `before_m` to
    `after_m` (rows of NED positions) over the step, so an encounter faster
    than the step is not missed; `fraction` (0..1) says when in the step the
    minimum falls. (inf, -1, -1, 0) when no pair comes nearer than `bound_m`.
    Pairs are swept in order of position along the axis the fleet spreads most
    on: only those closer along it than the bound plus what two vehicles can move
    in the step are looked at, so a large fleet costs about one pass once the
    bound is small.
    """
    n = before_m.shape[0]
    travel = 0.0
    for i in range(n):
        d0 = after_m[i, 0] - before_m[i, 0]
        d1 = after_m[i, 1] - before_m[i, 1]
        d2 = after_m[i, 2] - before_m[i, 2]
        travel = max(travel, math.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
    axis = _sweep_axis(before_m[:, 0], before_m[:, 1])
    order = np.argsort(before_m[:, axis])
    best, best_i, best_j, best_f = bound_m, -1, -1, 0.0
    for a in range(n):
        i = order[a]
        for b in range(a + 1, n):
            j = order[b]
            if before_m[j, axis] - before_m[i, axis] > best + 2.0 * travel:
                break
            r0, r1, r2 = (
                before_m[i, 0] - before_m[j, 0],
                before_m[i, 1] - before_m[j, 1],
                before_m[i, 2] - before_m[j, 2],
            )
            v0 = after_m[i, 0] - after_m[j, 0] - r0
            v1 = after_m[i, 1] - after_m[j, 1] - r1
            v2 = after_m[i, 2] - after_m[j, 2] - r2
            v_sq = v0 * v0 + v1 * v1 + v2 * v2
            f = 0.0
            if v_sq > 0.0:
                f = min(1.0, max(0.0, -(r0 * v0 + r1 * v1 + r2 * v2) / v_sq))
            d0, d1, d2 = r0 + f * v0, r1 + f * v1, r2 + f * v2
            distance = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if distance < best:
                best, best_i, best_j, best_f = distance, min(i, j), max(i, j), f
    if best_i < 0:
        return math.inf, -1, -1, 0.0
    return best, best_i, best_j, best_f


@dataclass(frozen=True)
class Separation:
    """The closest two vehicles have come (3-D), and when.

    Attributes
    ----------
    distance_m : float
        Smallest distance between two vehicles' centres so far, metres (inf
        for fewer than two vehicles).
    pair : tuple of int
        The two vehicles (0-based, lower first); (-1, -1) if none.
    time_s : float
        Simulation time it happened, seconds.
    """

    distance_m: float = math.inf
    pair: tuple[int, int] = (-1, -1)
    time_s: float = 0.0


@dataclass(frozen=True)
class WaypointReached:
    """Vehicle `vehicle` (0-based) came inside the acceptance radius of route item `index`."""

    vehicle: int
    index: int
    time_s: float


@dataclass(frozen=True)
class ProximityTelemetry:
    """Proximity-sensor state of one vehicle.

    Attributes
    ----------
    port_alert, starboard_alert : bool
    port_range_m, starboard_range_m : float or None
        Range to the nearest detected obstacle edge, metres; None when clear.
    heading_offset_rad : float
        Avoidance offset added to the heading command (+ starboard, - port).
    """

    port_alert: bool
    starboard_alert: bool
    port_range_m: float | None
    starboard_range_m: float | None
    heading_offset_rad: float


@dataclass(frozen=True)
class Telemetry:
    """Snapshot of one vehicle: SI units, local NED frame, total (trim + perturbation) values.

    Attributes
    ----------
    time_s : float
    north_m, east_m, down_m : float
        Position from the mission origin.
    u_mps, v_mps, w_mps : float
        Body-axes velocity.
    p_radps, q_radps, r_radps : float
        Body rates.
    phi_rad, theta_rad, psi_rad : float
        Euler attitude (bank, pitch, heading).
    velocity_north_mps, velocity_east_mps, velocity_down_mps : float
        Ground velocity.
    fitness : float
        Primary-sensor fitness, 0..1.
    proximity : ProximityTelemetry
        As read at the last controller update (at most one controller period old).
    current_index : int or None
        Route item being flown; None while orbiting.
    """

    time_s: float
    north_m: float
    east_m: float
    down_m: float
    u_mps: float
    v_mps: float
    w_mps: float
    p_radps: float
    q_radps: float
    r_radps: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    velocity_north_mps: float
    velocity_east_mps: float
    velocity_down_mps: float
    fitness: float
    proximity: ProximityTelemetry
    current_index: int | None


@dataclass(frozen=True)
class FleetSnapshot:
    """The whole fleet at one instant, arrays with one row per vehicle (cheap to record).

    Fields are as in :class:`Telemetry`; `attitude_rad` is (phi, theta, psi) with psi
    wrapped to [-pi, pi).
    """

    time_s: float
    position_ned_m: NDArray[np.float64]
    velocity_ned_mps: NDArray[np.float64]
    body_velocity_mps: NDArray[np.float64]
    body_rates_radps: NDArray[np.float64]
    attitude_rad: NDArray[np.float64]
    fitness: NDArray[np.float64]
    proximity: ProximityReading
    heading_offset_rad: NDArray[np.float64]

    def vehicle(self, i: int, current_index: int | None) -> Telemetry:
        """One vehicle's row as a :class:`Telemetry`."""
        return self._telemetry(self._table(slice(i, i + 1))[0], current_index)

    def vehicles(self) -> list[Telemetry]:
        """Every vehicle's row as a :class:`Telemetry` (``current_index`` None)."""
        return [self._telemetry(row, None) for row in self._table(slice(None))]

    def _table(self, rows: slice) -> list[list[float]]:
        # One conversion to Python floats for the whole table: per-element float() of
        # numpy scalars cost more than the rest of a vehicle's step.
        columns = (
            self.position_ned_m[rows],
            self.body_velocity_mps[rows],
            self.body_rates_radps[rows],
            self.attitude_rad[rows],
            self.velocity_ned_mps[rows],
            self.fitness[rows, None],
            self.proximity.port_range_m[rows, None],
            self.proximity.starboard_range_m[rows, None],
            self.heading_offset_rad[rows, None],
        )
        table: list[list[float]] = np.hstack(columns).tolist()
        return table

    def _telemetry(self, row: list[float], current_index: int | None) -> Telemetry:
        n, e, d, u, v, w, p, q, r, phi, theta, psi, vn, ve, vd, fit, port, stbd, offset = row
        port_alert, stbd_alert = math.isfinite(port), math.isfinite(stbd)
        return Telemetry(
            time_s=self.time_s,
            north_m=n,
            east_m=e,
            down_m=d,
            u_mps=u,
            v_mps=v,
            w_mps=w,
            p_radps=p,
            q_radps=q,
            r_radps=r,
            phi_rad=phi,
            theta_rad=theta,
            psi_rad=psi,
            velocity_north_mps=vn,
            velocity_east_mps=ve,
            velocity_down_mps=vd,
            fitness=fit,
            proximity=ProximityTelemetry(
                port_alert=port_alert,
                starboard_alert=stbd_alert,
                port_range_m=port if port_alert else None,
                starboard_range_m=stbd if stbd_alert else None,
                heading_offset_rad=offset,
            ),
            current_index=current_index,
        )


@dataclass(frozen=True)
class StartPose:
    """Where a vehicle starts, in trimmed level flight: metres from the origin, heading rad."""

    north_m: float
    east_m: float
    altitude_m: float
    psi_rad: float = 0.0


class Fleet:
    """N simulated Pumas in one world, stepped 0.2 s (``dm.control_dt_s``) at a time.

    Parameters
    ----------
    dm : DiscreteModel
        The discretised model (sets the step, the controller period and the physics step).
    world : World
        Targets and obstacles.
    starts : sequence of StartPose
        One per vehicle; vehicle i is ``starts[i]``.
    config : VehicleConfig or sequence of VehicleConfig
        Shared, or one per vehicle.
    rng : numpy.random.Generator
        Source of turbulence; the only randomness in the simulation.
    gust_mps : float
        Standard deviation of the random body-velocity kick per step (0.2 s),
        m/s (0 for still air).
    sensor : NoisyPrimarySensor, optional
        The primary sensor's errors; without, it reads the exact fitness.

    Notes
    -----
    A vehicle with no route, or past its last item, orbits clockwise at trim
    speed around the last waypoint (or where it was when the route was
    cleared): the linear model has no hover.
    """

    def __init__(
        self,
        dm: DiscreteModel,
        world: World,
        starts: Sequence[StartPose],
        config: VehicleConfig | Sequence[VehicleConfig],
        rng: np.random.Generator,
        gust_mps: float = 0.0,
        sensor: NoisyPrimarySensor | None = None,
    ) -> None:
        n = len(starts)
        self._dm = dm
        self._world = world
        self._rng = rng
        self._gust_mps = gust_mps
        self._sensor = sensor
        self._configs = [config] * n if isinstance(config, VehicleConfig) else list(config)
        if len(self._configs) != n:
            raise ValueError(f"{len(self._configs)} configs for {n} vehicles")
        self._packed = pack_config(self._configs, dm.controller_dt_s)
        cruise = np.array([s.altitude_m for s in starts], dtype=np.float64)
        self._state = trimmed_state(
            dm,
            np.array([s.north_m for s in starts], dtype=np.float64),
            np.array([s.east_m for s in starts], dtype=np.float64),
            cruise,
            np.array([s.psi_rad for s in starts], dtype=np.float64),
        )
        self._cruise_altitude_m = cruise
        self._routes: list[tuple[Waypoint, ...]] = [() for _ in range(n)]
        self._current: list[int] = [0] * n
        self._target_north_m = self._state.position_ned_m[:, 0].copy()
        self._target_east_m = self._state.position_ned_m[:, 1].copy()
        self._target_altitude_m = cruise.copy()
        self._acceptance_m = np.array([c.acceptance_radius_m for c in self._configs])
        self._orbiting = np.ones(n, dtype=bool)
        self._separation = Separation()
        self._track_separation(self._state.position_ned_m, 0.0)

    @property
    def size(self) -> int:
        """Number of vehicles."""
        return len(self._routes)

    @property
    def time_s(self) -> float:
        """Simulation time, seconds."""
        return self._state.time_s

    @property
    def state(self) -> FleetState:
        """The current state arrays (read-only by convention)."""
        return self._state

    @property
    def control_dt_s(self) -> float:
        """The step, seconds: the time one :meth:`step` advances (controllers run
        ``dm.control_substeps`` times in it)."""
        return self._dm.control_dt_s

    def config(self, vehicle: int) -> VehicleConfig:
        """The run-time configuration of a vehicle."""
        return self._configs[vehicle]

    def set_config(self, vehicle: int, config: VehicleConfig) -> None:
        """Change a vehicle's configuration; takes effect at the next step."""
        self._configs[vehicle] = config
        self._packed = pack_config(self._configs, self._dm.controller_dt_s)
        if not self._orbiting[vehicle]:  # a held vehicle (:meth:`hold`) keeps orbiting
            self._steer_to_current(vehicle)

    def route(self, vehicle: int) -> tuple[tuple[Waypoint, ...], int]:
        """A vehicle's route and its current index (== len(route) once finished)."""
        return self._routes[vehicle], self._current[vehicle]

    def set_route(self, vehicle: int, waypoints: Sequence[Waypoint], current: int = 0) -> None:
        """Replace a vehicle's route at once and turn toward item `current`.

        An empty route (or `current` past the end) makes the vehicle orbit where it is.
        """
        if not 0 <= current <= len(waypoints):
            raise IndexError(f"current item {current} outside a route of {len(waypoints)}")
        self._routes[vehicle] = tuple(waypoints)
        self._current[vehicle] = current
        if current == len(waypoints):
            self._orbit(vehicle, *self._state.position_ned_m[vehicle, :2])
        else:
            self._steer_to_current(vehicle)

    def set_current(self, vehicle: int, index: int) -> None:
        """Jump to route item `index` of the current route."""
        self.set_route(vehicle, self._routes[vehicle], index)

    def hold(self, vehicle: int, north_m: float, east_m: float) -> None:
        """Orbit (`north_m`, `east_m`), metres, keeping the route and its current item.

        A vehicle far from the centre flies to it first (the orbit's vector field
        points straight at a centre many radii away); :meth:`resume` takes the
        route up again.
        """
        self._orbit(vehicle, north_m, east_m)

    def resume(self, vehicle: int) -> None:
        """Fly the route again from its current item (after :meth:`hold`).

        A finished route orbits its last item, as it did when it ended; no route
        at all orbits where the vehicle is.
        """
        route, index = self._routes[vehicle], self._current[vehicle]
        if index < len(route):
            self._steer_to_current(vehicle)
        elif route:
            self._orbit(vehicle, route[-1].north_m, route[-1].east_m)
        else:
            self._orbit(vehicle, *self._state.position_ned_m[vehicle, :2])

    def _orbit(self, vehicle: int, north_m: float, east_m: float) -> None:
        self._orbiting[vehicle] = True
        self._target_north_m[vehicle] = north_m
        self._target_east_m[vehicle] = east_m

    def _steer_to_current(self, vehicle: int) -> None:
        route, index = self._routes[vehicle], self._current[vehicle]
        if index >= len(route):
            return
        wp = route[index]
        cfg = self._configs[vehicle]
        self._orbiting[vehicle] = False
        self._target_north_m[vehicle] = wp.north_m
        self._target_east_m[vehicle] = wp.east_m
        self._target_altitude_m[vehicle] = (
            self._cruise_altitude_m[vehicle] if wp.altitude_m is None else wp.altitude_m
        )
        self._acceptance_m[vehicle] = (
            cfg.acceptance_radius_m if wp.acceptance_radius_m is None else wp.acceptance_radius_m
        )

    def _advance_routes(self) -> list[WaypointReached]:
        pos = self._state.position_ned_m
        reached = (
            within_acceptance(
                pos[:, 0], pos[:, 1], self._target_north_m, self._target_east_m, self._acceptance_m
            )
            & ~self._orbiting
        )
        events: list[WaypointReached] = []
        if not reached.any():  # most steps reach nothing: skip the index search
            return events
        # Python per vehicle only where a waypoint was reached this step.
        for vehicle in np.flatnonzero(reached).tolist():
            index = self._current[vehicle]
            events.append(WaypointReached(vehicle, index, self._state.time_s))
            self._current[vehicle] = index + 1
            if index + 1 == len(self._routes[vehicle]):
                wp = self._routes[vehicle][index]
                self._orbit(vehicle, wp.north_m, wp.east_m)
            else:
                self._steer_to_current(vehicle)
        return events

    def step(self) -> list[WaypointReached]:
        """Advance one step (its controller periods in one compiled call); returns the
        waypoints reached at its start."""
        events = self._advance_routes()
        steering = Steering(
            north_m=self._target_north_m,
            east_m=self._target_east_m,
            altitude_m=self._target_altitude_m,
            orbiting=self._orbiting,
        )
        gust = (
            self._rng.normal(0.0, self._gust_mps, size=(self.size, 3))
            if self._gust_mps > 0.0
            else None
        )
        before = self._state
        self._state = fly(self._dm, self._packed, self._world, before, steering, gust)
        self._track_separation(before.position_ned_m, self._dm.control_dt_s)
        return events

    @property
    def separation(self) -> Separation:
        """The closest approach of two vehicles since the start (checked every step)."""
        return self._separation

    def _track_separation(self, before_m: NDArray[np.float64], step_s: float) -> None:
        """Fold the step just flown (`step_s` seconds, from `before_m`) into the separation."""
        distance, i, j, fraction = _closest_pair(
            before_m, self._state.position_ned_m, self._separation.distance_m
        )
        if i >= 0:
            when_s = self._state.time_s - (1.0 - fraction) * step_s
            self._separation = Separation(distance, (i, j), when_s)

    def snapshot(self) -> FleetSnapshot:
        """All vehicles' telemetry as arrays (computes the primary sensor's fitness)."""
        st = self._state
        model = self._dm.model
        x = st.x
        body = x[:, S.U : S.W + 1] + np.array([model.trim_u_mps, 0.0, model.trim_w_mps])
        attitude = x[:, S.PHI : S.PSI + 1] + model.trim_attitude_rad
        attitude[:, 2] = wrap_pi(attitude[:, 2])
        fitness = scan_fitness(
            st.position_ned_m[:, 0],
            st.position_ned_m[:, 1],
            self._world.targets,
            self._packed.scan_radius_m,
        )
        if self._sensor is not None:
            fitness = self._sensor.read(st.time_s, fitness, self._dm.control_dt_s)
        return FleetSnapshot(
            time_s=st.time_s,
            position_ned_m=st.position_ned_m,
            velocity_ned_mps=st.velocity_ned_mps,
            body_velocity_mps=body,
            body_rates_radps=x[:, S.P : S.R + 1],
            attitude_rad=attitude,
            fitness=fitness,
            proximity=st.proximity,
            heading_offset_rad=st.heading_offset_rad,
        )

    def telemetry(self, vehicle: int) -> Telemetry:
        """One vehicle's telemetry snapshot."""
        index = None if self._orbiting[vehicle] else self._current[vehicle]
        return self.snapshot().vehicle(vehicle, index)
