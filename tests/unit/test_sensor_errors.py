"""The primary sensor: exact without world.sensor, erring as the mission says with it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from geometry.circles import fitness
from protocol.mission_file import SensorModel, load_mission
from simfleet.fleet_host import FleetHost
from simfleet.scenario import make_fleet
from simfleet.sensors import NoisyPrimarySensor, SensorErrors
from simfleet.sim import StartPose

ROOT = Path(__file__).resolve().parents[2]
NOISY = SensorErrors(fitness_noise_sd=0.05, detection_probability=0.9, false_alarm_rate_per_s=0.002)


def test_without_world_sensor_readings_are_the_exact_overlap_fitness() -> None:
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    assert mission.world.sensor is None
    target = mission.world.targets[0]
    # Orbiting where it starts, 300 m south of the target: readings from 0 to near 1.
    start = StartPose(target.north_m - 300.0, target.east_m, mission.altitude_m)
    fleet = make_fleet(mission, [start])
    seen = []
    for _ in range(400):
        fleet.step()
        snap = fleet.snapshot()
        north_m, east_m = snap.position_ned_m[0, :2]
        exact = fitness(
            np.hypot(north_m - target.north_m, east_m - target.east_m),
            mission.search.scan_radius_m,
            target.radius_m,
        )
        assert snap.fitness[0] == exact  # bit for bit: no noise drawn, no rounding
        seen.append(float(exact))
    assert min(seen) == 0.0
    assert max(seen) > 0.5


def test_noisy_sensor_misses_adds_noise_and_raises_false_alarms_at_the_given_rates() -> None:
    n = 40_000
    sensor = NoisyPrimarySensor(NOISY, run_seed=1, system_ids=[1, 2, 3, 4])
    exact = np.array([0.5, 0.5, 0.0, 0.0])
    readings = np.array([sensor.read(0.2 * k, exact, 0.2) for k in range(n)])
    on_target = readings[:, :2].ravel()
    missed = on_target == 0.0
    assert abs(missed.mean() - 0.1) < 0.01
    assert abs(on_target[~missed].mean() - 0.5) < 0.002
    assert abs(on_target[~missed].std() - 0.05) < 0.002
    off_target = readings[:, 2:].ravel()
    false_alarms = off_target[off_target > 0.0]
    # 0.002 per second over 2 x 40 000 readings of 0.2 s: 32 expected.
    assert 15 <= false_alarms.size <= 55
    assert false_alarms.max() <= 1.0


def test_noisy_readings_are_reproducible_and_each_vehicles_own() -> None:
    exact = np.array([0.3, 0.0, 0.7])
    whole = NoisyPrimarySensor(NOISY, run_seed=7, system_ids=[1, 2, 3])
    alone = NoisyPrimarySensor(NOISY, run_seed=7, system_ids=[3])
    for k in range(200):
        reading = whole.read(0.2 * k, exact, 0.2)
        # A second snapshot at the same instant reads the same (no new draw).
        assert np.array_equal(whole.read(0.2 * k, exact, 0.2), reading)
        assert alone.read(0.2 * k, exact[2:], 0.2)[0] == reading[2]
    other_seed = NoisyPrimarySensor(NOISY, run_seed=8, system_ids=[3])
    assert not all(
        other_seed.read(0.2 * k, exact[2:], 0.2)[0] == alone.read(0.2 * k, exact[2:], 0.2)[0]
        for k in range(200, 400)
    )


def test_a_fleet_host_with_world_sensor_reads_noisy_fitness_deterministically() -> None:
    mission = load_mission(ROOT / "missions" / "paper-random-noisy.yaml")
    assert mission.world.sensor == SensorModel(0.05, 0.9, 0.002)
    runs = []
    for _ in range(2):
        host = FleetHost(mission, seed=3)
        values = []
        for _ in range(50):
            host.step()
            values.append(host.fleet.snapshot().fitness.copy())
        runs.append(np.array(values))
    assert np.array_equal(runs[0], runs[1])
