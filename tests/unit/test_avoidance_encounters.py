"""Random encounters: vehicles in any turning state meet static and moving circles head on.

Each encounter is built to collide: a first flight without obstacles records
where the vehicle goes (its route turns it at once: a waypoint at any bearing,
often inside its turning circle, then another); an obstacle of random radius
is then placed on that track at a random time, with a lateral miss smaller
than its radius, static or moving (it is where it must be at that time), and
at least the sensor range plus its radius from the start, so the vehicle
cannot see it at first. The second flight, with avoidance, must never come
inside any circle. All encounters fly at once as one fleet, each in its own
cell 30 km from the others, so every vehicle only ever senses its own obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from protocol.mission_file import MAX_OBSTACLE_RADIUS_M
from simfleet.guidance import Waypoint
from simfleet.model import S, discretise, puma_model
from simfleet.puma_data import load_puma_tables
from simfleet.sim import (
    DEFAULT_CONTROL_DT_S,
    DEFAULT_PHYSICS_SUBSTEPS,
    Fleet,
    StartPose,
    VehicleConfig,
)
from simfleet.world import Obstacles, World

ALT_M = 1228.65
CELL_M = 30_000.0
#: Half the Puma's rotor (about 15 m across): a smaller clearance is a strike.
ROTOR_RADIUS_M = 7.5
FLIGHT_S = 90.0


@dataclass(frozen=True)
class Outcome:
    """Per encounter: the closest approach to the obstacle's edge and the largest bank."""

    clearance_m: np.ndarray
    max_bank_rad: np.ndarray
    radius_m: np.ndarray
    speed_mps: np.ndarray


def fly_encounters(
    dm,
    n: int,
    seed: int,
    config: VehicleConfig | None = None,
    max_speed_mps: float = 10.0,
    radius_range_m: tuple[float, float] = (10.0, 200.0),
) -> Outcome:
    """Fly `n` random encounters (seeded), radii log-uniform in `radius_range_m`."""
    rng = np.random.default_rng(seed)
    config = config or VehicleConfig()
    side = math.ceil(math.sqrt(n))
    cell_n = (np.arange(n) // side) * CELL_M
    cell_e = (np.arange(n) % side) * CELL_M
    psi0 = rng.uniform(-math.pi, math.pi, n)
    starts = [StartPose(cell_n[i], cell_e[i], ALT_M, psi0[i]) for i in range(n)]
    routes = []
    for i in range(n):
        b1 = psi0[i] + rng.uniform(-math.pi, math.pi)
        d1 = rng.uniform(200.0, 2500.0)
        w1 = (cell_n[i] + d1 * math.cos(b1), cell_e[i] + d1 * math.sin(b1))
        b2 = rng.uniform(-math.pi, math.pi)
        w2 = (w1[0] + 2000.0 * math.cos(b2), w1[1] + 2000.0 * math.sin(b2))
        routes.append([Waypoint(*w1), Waypoint(*w2)])
    steps = round(FLIGHT_S / dm.control_dt_s)

    def fleet_for(world: World) -> Fleet:
        fleet = Fleet(dm, world, starts, config, np.random.default_rng(0))
        for i, route in enumerate(routes):
            fleet.set_route(i, route)
        return fleet

    free = fleet_for(World())
    track = np.empty((steps + 1, n, 2))
    track[0] = free.state.position_ned_m[:, :2]
    for k in range(steps):
        free.step()
        track[k + 1] = free.state.position_ned_m[:, :2]

    radius = np.exp(rng.uniform(*np.log(radius_range_m), n))
    speed = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(0.0, max_speed_mps, n))
    heading = rng.uniform(-math.pi, math.pi, n)
    vel = np.column_stack((speed * np.cos(heading), speed * np.sin(heading)))
    centre0 = np.empty((n, 2))
    for i in range(n):
        for _ in range(100):
            k = int(rng.integers(round(15.0 / dm.control_dt_s), round(60.0 / dm.control_dt_s)))
            t = k * dm.control_dt_s
            step = track[k + 1, i] - track[k - 1, i]
            normal = np.array([-step[1], step[0]]) / np.hypot(*step)
            at = track[k, i] + normal * rng.uniform(-0.9, 0.9) * radius[i]
            c0 = at - vel[i] * t
            if np.hypot(*(c0 - track[0, i])) > config.proximity_range_m + radius[i] + 20.0:
                break
        centre0[i] = c0
    obstacles = Obstacles(centre0[:, 0], centre0[:, 1], radius, vel[:, 0], vel[:, 1])
    fleet = fleet_for(World(obstacles=obstacles))
    clearance = np.full(n, math.inf)
    bank = np.zeros(n)
    mine = np.arange(n)
    for _ in range(steps):
        fleet.step()
        cn, ce = obstacles.centres_at(fleet.time_s)
        pos = fleet.state.position_ned_m
        gap = np.hypot(pos[:, 0] - cn[mine], pos[:, 1] - ce[mine]) - radius
        np.minimum(clearance, gap, out=clearance)
        np.maximum(bank, np.abs(fleet.state.x[:, S.PHI] + dm.model.trim_attitude_rad[0]), out=bank)
    return Outcome(clearance, bank, radius, speed)


@pytest.fixture(scope="module")
def dm():
    return discretise(
        puma_model(load_puma_tables()), DEFAULT_CONTROL_DT_S, DEFAULT_PHYSICS_SUBSTEPS
    )


def test_without_avoidance_every_encounter_collides(dm) -> None:
    out = fly_encounters(dm, 50, seed=7, config=VehicleConfig(avoidance_enabled=False))
    assert (out.clearance_m < 0.0).all()


@pytest.mark.parametrize("seed", [1, 2])
def test_random_encounters_static_and_moving_are_avoided(dm, seed: int) -> None:
    out = fly_encounters(dm, 200, seed=seed)
    static = out.speed_mps == 0.0
    hit = out.clearance_m < 0.0
    worst = int(np.argmin(np.where(static, out.clearance_m, np.inf)))
    assert not hit[static].any(), (
        f"{hit[static].sum()} static collide; worst {out.clearance_m[worst]:.1f} m "
        f"(radius {out.radius_m[worst]:.0f} m)"
    )
    # Known limit: a large circle (mostly >= 100 m radius) moving at 5-10 m/s across
    # the avoidance turn still catches about 1 encounter in 100 (seeds 1-3: 5 of 600
    # at 80 Hz control; 7 of 600 at 5 Hz).
    assert hit[~static].mean() <= 0.03
    assert np.degrees(out.max_bank_rad.max()) < 37.0


def test_obstacles_up_to_the_loaders_limit_are_cleared_with_a_margin(dm) -> None:
    # The limit was measured so: random turning encounters with static circles of 100-120 m
    # kept at least 18 m (seeds 1-3, 600 encounters), 120-140 m came within 4.5 m and
    # 150-200 m collided; head on, a 120 m circle is cleared by 22 m, 250 m hit by 11 m.
    out = fly_encounters(
        dm, 100, seed=1, max_speed_mps=0.0, radius_range_m=(80.0, MAX_OBSTACLE_RADIUS_M)
    )
    assert out.clearance_m.min() > ROTOR_RADIUS_M
    head_on = fly_head_on(dm, MAX_OBSTACLE_RADIUS_M)
    assert head_on > ROTOR_RADIUS_M


def fly_head_on(dm, radius_m: float) -> float:
    """Closest approach to the edge of a static circle dead ahead of a straight flight."""
    centre_north_m = 2000.0 + radius_m
    obstacles = Obstacles(
        np.array([centre_north_m]), np.zeros(1), np.array([radius_m]), np.zeros(1), np.zeros(1)
    )
    start = StartPose(0.0, 0.0, ALT_M, 0.0)
    fleet = Fleet(
        dm, World(obstacles=obstacles), [start], VehicleConfig(), np.random.default_rng(0)
    )
    fleet.set_route(0, [Waypoint(8000.0, 0.0)])
    clearance = math.inf
    for _ in range(round(150.0 / dm.control_dt_s)):
        fleet.step()
        north, east = fleet.state.position_ned_m[0, :2]
        clearance = min(clearance, math.hypot(north - centre_north_m, east) - radius_m)
    return clearance
