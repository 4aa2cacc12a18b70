"""Mission files load into typed objects; user errors are one line naming file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from protocol.mission_file import MissionFileError, MissionPlan, load_mission, load_plan

ROOT = Path(__file__).resolve().parents[2]

VALID = """
name: t
origin: {lat: 55.0, lon: -4.0}
area: {north_m: [0, 4000], east_m: [0, 3000]}
swarm: {size: 4, entry: {north_m: -300, east_m: -300}}
world:
  targets: [{north_m: 2600, east_m: 2900, radius_m: 250}]
  obstacles:
    - {north_m: 800, east_m: 3000, radius_m: 20, velocity_mps: {north: 0, east: -5}}
waypoints:
  1: [{north_m: 0, east_m: 0}, {north_m: 2000, east_m: 0}]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "m.yaml"
    path.write_text(text)
    return path


def test_paper_mission_loads_with_the_papers_parameters() -> None:
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    assert mission.swarm.size == 4
    assert mission.search.bits_per_axis == 4
    assert mission.search.taboo_radius_m == 200
    assert mission.search.pinpointers == 3
    assert mission.altitude_m == pytest.approx(1228.65)
    assert mission.world.targets[0].radius_m == 250


def test_defaults_fill_the_search_section(tmp_path: Path) -> None:
    mission = load_mission(write(tmp_path, VALID))
    assert mission.search.strategy == "paper"
    assert mission.search.acceptance_radius_m == 200
    assert mission.search.time_limit_s == 3600
    assert mission.world.obstacles[0].velocity_east_mps == -5
    assert [p.north_m for p in mission.waypoints[1]] == [0, 2000]


def test_plan_holds_no_world(tmp_path: Path) -> None:
    plan = load_plan(write(tmp_path, VALID))
    assert type(plan) is MissionPlan
    assert not hasattr(plan, "world")
    assert not hasattr(plan, "waypoints")


@pytest.mark.parametrize(
    ("edit", "key", "problem"),
    [
        (("swarm: {size: 4,", "swarm: {colour: red, size: 4,"), "swarm.colour", "unknown key"),
        (("name: t", "name: t\nspeed: 3"), "speed", "unknown key"),
        (("size: 4", "size: 0"), "swarm.size", "between 1 and 250"),
        (("size: 4", "size: four"), "swarm.size", "must be an integer"),
        (("radius_m: 250", "radius_m: -1"), "world.targets[0].radius_m", "must be > 0"),
        (("east_m: [0, 3000]", "east_m: [3000, 3000]"), "area.east_m", "empty"),
        (("lat: 55.0", "lat: 95.0"), "origin.lat", "<= 90"),
        (
            ("north_m: 2000, east_m: 0}]", "north_m: x, east_m: 0}]"),
            "waypoints.1[1].north_m",
            "number",
        ),
        (("1: [", "7: ["), "waypoints.7", "between 1 and 4"),
        (("name: t", "name: t\nsearch: {strategy: greedy}"), "search.strategy", "one of"),
        (("name: t", "name: t\nsearch: {pinpointers: 5}"), "search.pinpointers", "between 1 and 3"),
        # Values the vehicles or the search cannot take (they crashed a run with a traceback).
        (("name: t", "name: t\nsearch: {pinpointers: 0}"), "search.pinpointers", "between 1 and 3"),
        (("name: t", "name: t\nsearch: {pinpointers: 4}"), "search.pinpointers", "between 1 and 3"),
        (
            ("name: t", "name: t\nsearch: {acceptance_radius_m: 5}"),
            "search.acceptance_radius_m",
            ">= 10",
        ),
        (
            ("name: t", "name: t\nsearch: {acceptance_radius_m: 2500}"),
            "search.acceptance_radius_m",
            "<= 2000",
        ),
        (("name: t", "name: t\nsearch: {scan_radius_m: 3000}"), "search.scan_radius_m", "<= 2000"),
        (("name: t", "name: t\nsearch: {scan_radius_m: 0.5}"), "search.scan_radius_m", ">= 1"),
        (("name: t", "name: t\naltitude_m: 10000000"), "altitude_m", "<= 6000"),
        (("size: 4", "size: 256"), "swarm.size", "between 1 and 250"),
        (("size: 4,", "size: 4, spacing_m: 1000000000,"), "swarm.spacing_m", "from the origin"),
        (("east_m: [0, 3000]", "east_m: [0, 100000000]"), "area", "from the origin"),
        (("lat: 55.0", "lat: 89.99"), "area", "off the globe"),
        (("north_m: 2000, east_m: 0}]", "north_m: 200000, east_m: 0}]"), "waypoints.1[1]", "km"),
        (("radius_m: 20,", "radius_m: 250,"), "world.obstacles[0].radius_m", "<= 120 m"),
        (
            ("name: t", "name: t\nsearch: {time_limit_s: 5000000}"),
            "search.time_limit_s",
            "<= 1e+06",
        ),
        (("origin: {lat: 55.0, lon: -4.0}\n", ""), "origin", "missing"),
        (("world:\n", "world:\n  sensor: {fog: 1}\n"), "world.sensor.fog", "unknown key"),
        (
            ("world:\n", "world:\n  sensor: {detection_probability: 1.5}\n"),
            "world.sensor.detection_probability",
            "<= 1",
        ),
        (
            ("world:\n", "world:\n  sensor: {fitness_noise_sd: -0.1}\n"),
            "world.sensor.fitness_noise_sd",
            ">= 0",
        ),
        (
            ("world:\n", "world:\n  sensor: {false_alarm_rate_per_s: often}\n"),
            "world.sensor.false_alarm_rate_per_s",
            "number",
        ),
    ],
)
def test_bad_values_give_one_line_naming_file_and_key(
    tmp_path: Path, edit: tuple[str, str], key: str, problem: str
) -> None:
    path = write(tmp_path, VALID.replace(*edit, 1))
    with pytest.raises(MissionFileError) as info:
        load_mission(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: {key}: ")
    assert problem in message


def test_world_sensor_is_read_and_absent_means_exact(tmp_path: Path) -> None:
    assert load_mission(write(tmp_path, VALID)).world.sensor is None
    noisy = VALID.replace(
        "world:\n",
        "world:\n  sensor: {fitness_noise_sd: 0.05, detection_probability: 0.9,"
        " false_alarm_rate_per_s: 0.002}\n",
    )
    sensor = load_mission(write(tmp_path, noisy)).world.sensor
    assert sensor is not None
    assert (sensor.fitness_noise_sd, sensor.detection_probability) == (0.05, 0.9)
    assert sensor.false_alarm_rate_per_s == 0.002


def test_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(MissionFileError, match=r"nope\.yaml: no such mission file"):
        load_mission(tmp_path / "nope.yaml")


def test_yaml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    path = write(tmp_path, "name: t\narea: {north_m: [0, 1]\n")
    with pytest.raises(MissionFileError, match=r"m\.yaml: line \d+: YAML syntax error"):
        load_mission(path)
