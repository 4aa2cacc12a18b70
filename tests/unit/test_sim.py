"""The fleet simulation: against continuous-time integrations, routes, events, telemetry."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from geometry.angles import wrap_pi
from simfleet.flight_control import DIRECTION, pack_gains
from simfleet.guidance import Waypoint, los_heading_rad
from simfleet.model import LinearModel, S, discretise, ned_velocity_mps, puma_model
from simfleet.puma_data import load_puma_tables
from simfleet.sim import (
    DEFAULT_CONTROL_DT_S,
    DEFAULT_CONTROL_SUBSTEPS,
    DEFAULT_PHYSICS_SUBSTEPS,
    Fleet,
    FleetState,
    StartPose,
    Steering,
    VehicleConfig,
    advance,
    control_update,
    fly,
    pack_config,
    trimmed_state,
)
from simfleet.world import Obstacles, Targets, World

ALT_M = 1228.65


@pytest.fixture(scope="module")
def dm():
    return discretise(
        puma_model(load_puma_tables()), DEFAULT_CONTROL_DT_S, DEFAULT_PHYSICS_SUBSTEPS
    )


def plant_rhs(model: LinearModel, x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The continuous plant: x' = A x + B c, then position' = the Euler transformation."""
    return np.concatenate((model.a @ x + model.b @ c, ned_velocity_mps(model, x)))


def test_physics_integration_stays_within_a_millimetre_of_the_continuous_plant() -> None:
    """The default physics step (ZOH at 80 Hz, trapezoidal position) against
    solve_ivp on the continuous plant, both flown by the same controller sampled
    at 5 Hz (so that each side holds its controls over 16 physics steps, and
    solve_ivp is called 300 times, not 4800), each loop closed on its own
    trajectory over a 60 s, 90 deg turn: isolates the integration error from the
    controller's sampling."""
    dm = discretise(
        puma_model(load_puma_tables()), DEFAULT_CONTROL_DT_S, DEFAULT_PHYSICS_SUBSTEPS, 1
    )
    model = dm.model
    cfg = pack_config([VehicleConfig()], dm.controller_dt_s)
    world = World()
    steering = Steering(np.array([0.0]), np.array([1e6]), np.array([ALT_M]), np.array([False]))
    start = trimmed_state(dm, np.zeros(1), np.zeros(1), np.array([ALT_M]), np.zeros(1))

    discrete: FleetState = start
    continuous: FleetState = start
    worst_m = 0.0
    for _ in range(round(60.0 / dm.control_dt_s)):
        discrete = advance(dm, control_update(dm, cfg, world, discrete, steering))
        commanded = control_update(dm, cfg, world, continuous, steering)
        y0 = np.concatenate((commanded.x[0], commanded.position_ned_m[0]))
        sol = solve_ivp(
            lambda _t, y, c: plant_rhs(model, y[:9], c),
            (0.0, dm.control_dt_s),
            y0,
            args=(commanded.controls[0],),
            rtol=1e-10,
            atol=1e-10,
        )
        y = sol.y[:, -1]
        x = y[None, :9]
        continuous = FleetState(
            time_s=commanded.time_s + dm.control_dt_s,
            x=x,
            position_ned_m=y[None, 9:],
            velocity_ned_mps=ned_velocity_mps(model, x),
            controls=commanded.controls,
            integral=commanded.integral,
            heading_command_rad=commanded.heading_command_rad,
            heading_offset_rad=commanded.heading_offset_rad,
            avoidance_hold_m=commanded.avoidance_hold_m,
            proximity=commanded.proximity,
            altitude_reference_m=commanded.altitude_reference_m,
        )
        gap = np.linalg.norm(discrete.position_ned_m - continuous.position_ned_m)
        worst_m = max(worst_m, float(gap))
    assert math.degrees(continuous.x[0, S.PSI]) == pytest.approx(90.0, abs=3.0)  # turned
    assert worst_m < 1e-3


def test_one_step_is_its_controller_periods_in_one_compiled_call(dm) -> None:
    """fly (what Fleet.step runs) is dm.control_substeps times control_update
    then advance, to rounding (the moving obstacles are placed at t0 + k dt, not
    at a time summed period by period), past moving obstacles, orbiting or not.
    The vehicles are kilometres apart: within sensor range fly sees the others
    where the step's start puts them, not where each period does."""
    assert dm.control_substeps == DEFAULT_CONTROL_SUBSTEPS > 1
    assert dm.controller_dt_s == pytest.approx(DEFAULT_CONTROL_DT_S / DEFAULT_CONTROL_SUBSTEPS)
    world = World(
        obstacles=Obstacles(
            np.array([350.0, 800.0]),
            np.array([0.0, 100.0]),
            np.array([30.0, 20.0]),
            np.array([0.0, -3.0]),
            np.array([0.0, 2.0]),
        )
    )
    cfg = pack_config([VehicleConfig()] * 3, dm.controller_dt_s)
    start = trimmed_state(
        dm, np.zeros(3), np.array([0.0, 3000.0, 6000.0]), np.full(3, ALT_M), np.zeros(3)
    )
    steering = Steering(
        np.full(3, 3000.0),
        np.array([0.0, 4000.0, 4000.0]),
        np.full(3, ALT_M),
        np.array([False, False, True]),
    )
    stepped = periods = start
    alerted = False
    for _ in range(100):
        stepped = fly(dm, cfg, world, stepped, steering)
        for _ in range(dm.control_substeps):
            periods = advance(dm, control_update(dm, cfg, world, periods, steering))
        alerted |= stepped.proximity.any_alert
        np.testing.assert_allclose(
            stepped.position_ned_m, periods.position_ned_m, rtol=0, atol=1e-9
        )
        np.testing.assert_allclose(stepped.x, periods.x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(stepped.controls, periods.controls, rtol=0, atol=1e-9)
        np.testing.assert_allclose(
            stepped.heading_offset_rad, periods.heading_offset_rad, rtol=0, atol=1e-9
        )
        np.testing.assert_allclose(
            stepped.proximity.port_range_m, periods.proximity.port_range_m, rtol=0, atol=1e-9
        )
    assert alerted  # the obstacle ahead of vehicle 0 was seen
    assert stepped.time_s == pytest.approx(20.0)


@pytest.fixture(scope="module")
def continuous_turn():
    """The whole closed loop in continuous time, 60 s, a 90 deg turn: solve_ivp on
    plant + controllers, dense output. ODE states: x (9), NED position (3), the four
    PID integrators and the heading filter. The four loops are the discrete ones'
    equations with dt -> 0: same gains, same output limits, the same conditional
    anti-windup, derivative on the measured rate (x' = A x + B c, solved together
    with c since c depends on it), and the heading filter's first-order lag
    h' = wrap(command - h) / tau limited to the same turn rate."""
    model = puma_model(load_puma_tables())
    cfg = VehicleConfig()
    gains = pack_gains([cfg.gains])
    kp, ki, kd, limit = gains.kp[0], gains.ki[0], gains.kd[0], gains.limit_rad[0]
    tau_s, turn_rate_radps = cfg.heading_filter.time_constant_s, cfg.heading_filter.rate_limit_radps
    rate_rows = [S.U, S.V, S.PSI]  # the loops whose measured rate is a row of x'
    # The derivative terms close an algebraic loop: raw = q - coupling @ clip(raw).
    coupling = np.zeros((4, 4))
    coupling[1:] = kd[1:, None] * model.b[rate_rows] * DIRECTION

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        x, pos, integral, heading = y[:9], y[9:12], y[12:16], y[16]
        vel = ned_velocity_mps(model, x)
        error = np.array([ALT_M + pos[2], -x[S.U], -x[S.V], float(wrap_pi(heading - x[S.PSI]))])
        rate_without_c = np.concatenate(([-vel[2]], (model.a @ x)[rate_rows]))
        q = kp * error + ki * integral - kd * rate_without_c
        raw = np.linalg.solve(np.eye(4) + coupling, q)  # exact while unsaturated
        for _ in range(50):
            new = q - coupling @ np.clip(raw, -limit, limit)
            if np.array_equal(new, raw):
                break
            raw = new
        out = np.clip(raw, -limit, limit)
        hold = (out != raw) & (error * raw > 0.0)
        command = float(los_heading_rad(pos[0], pos[1], 0.0, 1e6))
        heading_rate = np.clip(
            wrap_pi(command - heading) / tau_s, -turn_rate_radps, turn_rate_radps
        )
        return np.concatenate((plant_rhs(model, x, DIRECTION * out), error * ~hold, [heading_rate]))

    y0 = np.zeros(17)
    y0[11] = -ALT_M
    return solve_ivp(rhs, (0.0, 60.0), y0, rtol=1e-9, atol=1e-9, dense_output=True)


def worst_gap_to_continuous_m(continuous_turn, control_hz: float | None = None) -> float:
    """Largest distance, metres, between the simulator and the continuous closed loop.

    The simulator flies as a :class:`Fleet` does (:func:`fly`, 0.2 s steps, the
    gap taken after each), at the default controller rate when `control_hz` is
    None, else at `control_hz` (a whole number of updates per step) with the
    physics at 50 Hz or the control rate if faster.
    """
    model = puma_model(load_puma_tables())
    if control_hz is None:
        dm = discretise(model, DEFAULT_CONTROL_DT_S, DEFAULT_PHYSICS_SUBSTEPS)
    else:
        updates = round(DEFAULT_CONTROL_DT_S * control_hz)
        dm = discretise(
            model, DEFAULT_CONTROL_DT_S, updates * max(1, round(50.0 / control_hz)), updates
        )
    cfg = pack_config([VehicleConfig()], dm.controller_dt_s)
    steering = Steering(np.array([0.0]), np.array([1e6]), np.array([ALT_M]), np.array([False]))
    state = trimmed_state(dm, np.zeros(1), np.zeros(1), np.array([ALT_M]), np.zeros(1))
    worst_m = 0.0
    for _ in range(round(60.0 / dm.control_dt_s)):
        state = fly(dm, cfg, World(), state, steering)
        truth = continuous_turn.sol(state.time_s)[9:12]
        worst_m = max(worst_m, float(np.linalg.norm(state.position_ned_m[0] - truth)))
    assert math.degrees(state.x[0, S.PSI]) == pytest.approx(90.0, abs=3.0)  # it turned
    return worst_m


def test_the_default_closed_loop_stays_within_1_m_of_the_continuous_closed_loop(
    continuous_turn,
) -> None:
    """The issue's criterion at the default rates (80 Hz control and physics):
    discrete plant and controllers within 1 m of their continuous-time
    integration over a 60 s manoeuvre with a 90 deg turn (0.75 m; 0.60 m at
    100 Hz). The gap crosses 1 m at about 62 Hz control; 5 Hz is 12 m away
    (next test)."""
    assert worst_gap_to_continuous_m(continuous_turn) < 1.0


def test_the_gap_to_the_continuous_closed_loop_is_the_control_sampling_first_order(
    continuous_turn,
) -> None:
    """At 5 Hz control the gap is 12 m: what a lag of one control period
    makes of a 90 deg turn at 42.08 m/s (42.08 * sqrt(2) * 0.2 s = 11.9 m, the
    two paths' directions after the turn being 90 deg apart). It halves with
    the period, so it is the controllers' sampling, not the integration (that
    is within a millimetre, above)."""
    at_5_hz = worst_gap_to_continuous_m(continuous_turn, 5.0)
    at_10_hz = worst_gap_to_continuous_m(continuous_turn, 10.0)
    assert 10.0 < at_5_hz < 14.0
    assert at_10_hz == pytest.approx(at_5_hz / 2.0, rel=0.05)


def make_fleet(dm, n: int = 2, world: World | None = None, gust_mps: float = 0.0, seed: int = 1):
    starts = [StartPose(0.0, 300.0 * i, ALT_M, 0.0) for i in range(n)]
    return Fleet(
        dm, world or World(), starts, VehicleConfig(), np.random.default_rng(seed), gust_mps
    )


def run(fleet: Fleet, seconds: float):
    events = []
    for _ in range(round(seconds / fleet.control_dt_s)):
        events += fleet.step()
    return events


def test_waypoint_events_in_order_then_orbit_the_last_waypoint(dm) -> None:
    fleet = make_fleet(dm, n=1)
    fleet.set_route(0, [Waypoint(1000.0, 0.0), Waypoint(1000.0, 1500.0)])
    events = run(fleet, 200.0)
    assert [(e.vehicle, e.index) for e in events] == [(0, 0), (0, 1)]
    assert events[0].time_s < events[1].time_s
    assert fleet.telemetry(0).current_index is None  # route finished: orbiting
    # Orbiting the last waypoint at the orbit radius, still at trim speed (no hover).
    distances, speeds = [], []
    for _ in range(round(300.0 / fleet.control_dt_s)):
        fleet.step()
        t = fleet.telemetry(0)
        distances.append(math.hypot(t.north_m - 1000.0, t.east_m - 1500.0))
        speeds.append(math.hypot(t.velocity_north_mps, t.velocity_east_mps))
    late = slice(len(distances) // 2, None)
    assert np.mean(distances[late]) == pytest.approx(VehicleConfig().orbit_radius_m, rel=0.1)
    assert np.min(speeds) > 41.0


@pytest.mark.parametrize("radius_m", [800.0, 1500.0])
def test_orbit_settles_on_its_radius_not_outside_it(dm, radius_m: float) -> None:
    # The heading filter lags a steady turn; without a lead the circle settled 59 m wide
    # (859 m for 800 m) at any radius.
    config = replace(VehicleConfig(), orbit_radius_m=radius_m)
    fleet = Fleet(dm, World(), [StartPose(0.0, 0.0, ALT_M, 0.0)], config, np.random.default_rng(1))
    run(fleet, 500.0)
    distances = []
    for _ in range(round(200.0 / fleet.control_dt_s)):
        fleet.step()
        t = fleet.telemetry(0)
        distances.append(math.hypot(t.north_m, t.east_m))
    assert np.mean(distances) == pytest.approx(radius_m, abs=5.0)
    assert np.ptp(distances) < 5.0


def test_replacing_the_route_turns_to_the_new_current_item(dm) -> None:
    fleet = make_fleet(dm, n=1)
    fleet.set_route(0, [Waypoint(5000.0, 0.0)])
    run(fleet, 10.0)
    fleet.set_route(0, [Waypoint(9e9, 9e9), Waypoint(-3000.0, 0.0)], current=1)
    assert fleet.route(0)[1] == 1
    run(fleet, 90.0)
    t = fleet.telemetry(0)
    assert t.north_m < -1000.0  # turned round and flew south toward item 1
    bearing = math.atan2(0.0 - t.east_m, -3000.0 - t.north_m)
    assert abs(math.degrees(math.remainder(t.psi_rad - bearing, 2 * math.pi))) < 5.0
    assert -math.pi <= t.psi_rad < math.pi
    with pytest.raises(IndexError):
        fleet.set_route(0, [Waypoint(0.0, 0.0)], current=2)


def test_no_route_orbits_where_it_is(dm) -> None:
    fleet = make_fleet(dm, n=1)
    run(fleet, 300.0)
    t = fleet.telemetry(0)
    assert math.hypot(t.north_m, t.east_m) < 1.5 * VehicleConfig().orbit_radius_m


def test_per_item_acceptance_radius_and_altitude(dm) -> None:
    fleet = make_fleet(dm, n=1)
    fleet.set_route(0, [Waypoint(2000.0, 0.0, altitude_m=ALT_M + 50.0, acceptance_radius_m=20.0)])
    events = run(fleet, 60.0)
    assert events and events[0].index == 0
    assert -fleet.state.position_ned_m[0, 2] > ALT_M + 20.0  # climbing to the item's altitude
    north = fleet.state.position_ned_m[0, 0]
    assert north > 1980.0  # reached only inside 20 m, not the default 200 m


def test_same_seed_same_flight_other_seed_other_flight_with_turbulence(dm) -> None:
    flights = []
    for seed in (7, 7, 8):
        fleet = make_fleet(dm, gust_mps=0.05, seed=seed)
        for v in range(2):
            fleet.set_route(v, [Waypoint(3000.0, 1000.0 * v)])
        run(fleet, 30.0)
        flights.append(fleet.state.position_ned_m.copy())
    np.testing.assert_array_equal(flights[0], flights[1])
    assert not np.array_equal(flights[0], flights[2])


def test_telemetry_snapshot_holds_what_a_mavlink_node_needs(dm) -> None:
    world = World(
        targets=Targets(np.array([2000.0]), np.array([0.0]), np.array([250.0])),
        obstacles=Obstacles(
            np.array([350.0]), np.array([0.0]), np.array([30.0]), np.zeros(1), np.zeros(1)
        ),
    )
    fleet = make_fleet(dm, n=2, world=world)
    fleet.set_route(0, [Waypoint(3000.0, 0.0)])
    run(fleet, 1.0)
    t = fleet.telemetry(0)
    assert t.time_s == pytest.approx(1.0)
    assert t.u_mps == pytest.approx(42.08, abs=0.5)
    assert t.down_m == pytest.approx(-ALT_M, abs=1.0)
    # Obstacle dead ahead: both sectors see it. The reading is the one taken at the
    # last control update, 1 - 1/80 s in: edge at 350 - 0.9875 * 42.08 - 30 = 278.4 m.
    assert t.proximity.port_alert and t.proximity.starboard_alert
    assert t.proximity.starboard_range_m == pytest.approx(278.4, abs=0.5)
    assert t.proximity.heading_offset_rad == pytest.approx(math.pi / 2)
    assert t.current_index == 0
    # 300 m east, heading north: vehicle 0, turning toward it, is just in range abeam
    # to port; closing that slowly it sets off no avoidance.
    far = fleet.telemetry(1)
    assert far.proximity.port_alert and not far.proximity.starboard_alert
    assert far.proximity.heading_offset_rad == 0.0
    fleet.set_route(1, [Waypoint(5000.0, 300.0)])
    run(fleet, 46.5)  # vehicle 1 now about 300 m abeam of the target's centre
    t1 = fleet.telemetry(1)
    assert t1.north_m == pytest.approx(2000.0, abs=50.0)
    assert 0.0 < t1.fitness < 0.5


def test_config_changes_at_run_time(dm) -> None:
    fleet = make_fleet(dm, n=2)
    off = VehicleConfig(avoidance_enabled=False, proximity_range_m=100.0)
    fleet.set_config(1, off)
    assert fleet.config(1) == off
    assert fleet.config(0) == VehicleConfig()
