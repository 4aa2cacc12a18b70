"""From a mission file to the simulator's inputs: world, start poses, fleet.

The I/O edge's translation layer: it reads :mod:`protocol.mission_file`
objects and builds the pure core's own types, so the vehicle code never
sees a mission object.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from protocol.mission_file import Mission, Target
from simfleet.model import discretise, puma_model
from simfleet.puma_data import load_puma_tables
from simfleet.sensors import NoisyPrimarySensor, SensorErrors
from simfleet.sim import (
    DEFAULT_CONTROL_DT_S,
    DEFAULT_PHYSICS_SUBSTEPS,
    Fleet,
    StartPose,
    VehicleConfig,
)
from simfleet.world import Obstacles, Targets, World


def true_targets(mission: Mission, seed: int) -> tuple[Target, ...]:
    """The mission's fixed targets plus any drawn at random inside the area from ``seed``."""
    drawn: list[Target] = []
    spec = mission.world.random_targets
    if spec is not None:
        rng = np.random.default_rng([seed, 0x7A96E7])
        area = mission.area
        # Keep a drawn target's centre inside the area, as the searchers assume.
        for _ in range(spec.count):
            north_m = float(rng.uniform(area.north_m[0], area.north_m[1]))
            east_m = float(rng.uniform(area.east_m[0], area.east_m[1]))
            drawn.append(Target(north_m, east_m, spec.radius_m))
    return (*mission.world.targets, *drawn)


def world_of(mission: Mission, seed: int | None = None) -> World:
    """The simulator's world from a mission's ``world:`` section (seed: the mission's)."""
    targets = true_targets(mission, mission.search.seed if seed is None else seed)
    obstacles = mission.world.obstacles
    return World(
        targets=Targets(
            north_m=np.array([t.north_m for t in targets], dtype=np.float64),
            east_m=np.array([t.east_m for t in targets], dtype=np.float64),
            radius_m=np.array([t.radius_m for t in targets], dtype=np.float64),
        ),
        obstacles=Obstacles(
            north_m=np.array([o.north_m for o in obstacles], dtype=np.float64),
            east_m=np.array([o.east_m for o in obstacles], dtype=np.float64),
            radius_m=np.array([o.radius_m for o in obstacles], dtype=np.float64),
            velocity_north_mps=np.array([o.velocity_north_mps for o in obstacles]),
            velocity_east_mps=np.array([o.velocity_east_mps for o in obstacles]),
        ),
    )


def start_pose(mission: Mission, sysid: int, toward_ne: tuple[float, float]) -> StartPose:
    """Vehicle ``sysid`` starts at the swarm entry, spaced east, heading toward a point."""
    north, east = mission.swarm.start_ne(sysid)
    psi = math.atan2(toward_ne[1] - east, toward_ne[0] - north)
    return StartPose(north_m=north, east_m=east, altitude_m=mission.altitude_m, psi_rad=psi)


def area_centre(mission: Mission) -> tuple[float, float]:
    area = mission.area
    return (0.5 * (area.north_m[0] + area.north_m[1]), 0.5 * (area.east_m[0] + area.east_m[1]))


def make_fleet(
    mission: Mission,
    starts: Sequence[StartPose],
    *,
    avoidance: bool = True,
    gust_mps: float = 0.0,
    seed: int | None = None,
    system_ids: Sequence[int] | None = None,
) -> Fleet:
    """A fleet in the mission's world with the mission's sensor and waypoint settings.

    `system_ids` (default 1, 2, ...) are the vehicles' MAVLink ids, which seed each
    one's sensor errors where the mission's ``world.sensor`` asks for them.
    """
    config = VehicleConfig(
        acceptance_radius_m=mission.search.acceptance_radius_m,
        scan_radius_m=mission.search.scan_radius_m,
        avoidance_enabled=avoidance,
    )
    dm = discretise(puma_model(load_puma_tables()), DEFAULT_CONTROL_DT_S, DEFAULT_PHYSICS_SUBSTEPS)
    run_seed = mission.search.seed if seed is None else seed
    model = mission.world.sensor
    sensor = None
    if model is not None:
        ids = range(1, len(starts) + 1) if system_ids is None else system_ids
        errors = SensorErrors(
            model.fitness_noise_sd, model.detection_probability, model.false_alarm_rate_per_s
        )
        sensor = NoisyPrimarySensor(errors, run_seed, list(ids))
    return Fleet(
        dm,
        world_of(mission, run_seed),
        list(starts),
        config,
        np.random.default_rng(run_seed),
        gust_mps=gust_mps,
        sensor=sensor,
    )
