"""A station's search rebuilt from its events.jsonl is the search the station held."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gcs.launcher import fly_lockstep
from gcs.resume import replay_search
from gcs.run_log import EventLog, read_events
from gcs.search.strategy import SearchStrategy, make_strategy
from gcs.station import GroundStation
from protocol.mission_file import Mission, load_mission

#: Two vehicles, a small area: in lockstep (seed 1) both enter it at 10 s, the target
#: is seen at 51 s and pinpointed at 82 s.
MISSION = """\
name: resume-unit
origin: {lat: 55.8721, lon: -4.2882}
altitude_m: 1228.65
area: {north_m: [0, 2000], east_m: [0, 2000]}
swarm:
  size: 2
  entry: {north_m: -300, east_m: -300}
  spacing_m: 150
search:
  strategy: paper
  seed: 1
  time_limit_s: 900
world:
  targets:
    - {north_m: 1500, east_m: 1500, radius_m: 250}
"""


def flown_until(tmp_path: Path, cut_s: float) -> tuple[GroundStation, Path]:
    """The station of a lockstep run cut at mission time ``cut_s``, and its log."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    source = tmp_path / "m.yaml"
    source.write_text(MISSION)
    mission: Mission = load_mission(source)
    mission = replace(mission, search=replace(mission.search, time_limit_s=cut_s))
    path = tmp_path / "events.jsonl"
    with EventLog(path) as log:
        flight = fly_lockstep(mission, on_event=log.write)
    return flight.station, path


def rebuilt(station: GroundStation, records: list[dict[str, Any]]) -> SearchStrategy:
    strategy = make_strategy(station.config, np.random.default_rng(station.plan.search.seed))
    done = replay_search(records, strategy, station.expected_ids)
    assert done.plans_diverged == 0
    return strategy


def state(strategy: SearchStrategy, ids: tuple[int, ...]) -> dict[str, Any]:
    return {
        "targets": strategy.targets(),
        "roles": strategy.roles(),
        "mode": strategy.mode(),
        "coverage": strategy.coverage_fraction(),
        "plans": {v: strategy.plan(v) for v in ids},
        "done": strategy.done(),
    }


@pytest.mark.parametrize("cut_s", [6.0, 40.0, 65.0], ids=["migrating", "searching", "pinpointing"])
def test_search_rebuilt_from_the_log_is_the_one_the_station_held(
    tmp_path: Path, cut_s: float
) -> None:
    station, path = flown_until(tmp_path, cut_s)
    original = station.strategy
    copy = rebuilt(station, read_events(path))
    ids = station.expected_ids
    assert state(copy, ids) == state(original, ids)
    if cut_s > 60.0:
        assert copy.targets() and copy.mode() == "pinpoint"
    # The same generator state and taboo list: both plan the same points from here on.
    for v in ids:
        for now_s in (cut_s, cut_s + 30.0):
            assert copy.next_waypoints(v, now_s, 6) == original.next_waypoints(v, now_s, 6)
    assert copy.take_events() == original.take_events()


def test_a_torn_last_line_is_left_out_of_the_rebuild(tmp_path: Path) -> None:
    station, path = flown_until(tmp_path, 40.0)
    whole = read_events(path)
    readings = [r for r in whole if r["kind"] == "SensorReading"]
    with path.open("a") as file:
        file.write(json.dumps(readings[-1])[:30])
    assert read_events(path) == whole
    ids = station.expected_ids
    assert state(rebuilt(station, read_events(path)), ids) == state(station.strategy, ids)


def test_a_rebuild_from_part_of_the_log_is_the_search_at_that_time(tmp_path: Path) -> None:
    # The log of a run cut at 40 s, cut again where a run cut at 20 s ended, rebuilds
    # the 20 s run's search: a log holds the state at each of its lines.
    early, early_path = flown_until(tmp_path / "early", 20.0)
    late, late_path = flown_until(tmp_path / "late", 40.0)
    head = read_events(early_path)[:-1]  # all but its MissionEnded
    assert read_events(late_path)[: len(head)] == head
    ids = early.expected_ids
    assert state(rebuilt(late, head), ids) == state(early.strategy, ids)
