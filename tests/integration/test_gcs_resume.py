"""A killed ``gcs serve`` restarted with ``--resume`` goes on with the search it lost.

Real processes over loopback UDP: ``simfleet up`` flies on while the station is
SIGKILLed mid-search; the restarted station rebuilds the search from
``events.jsonl``, reads back each vehicle's mission and ends with the target
pinpointed, its log the killed one's with the rest appended.
"""

from __future__ import annotations

import math
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from gcs.cli import main
from gcs.run_log import read_events
from gcs.station import GCS_COMPONENT_ID, GCS_SYSTEM_ID
from gcs.tlog import read_tlog
from protocol.codec import Codec
from protocol.dialect_module import mavlink
from tests.fleet_process import LOOPBACK, FleetProcess, free_udp_port, write_mission
from tests.integration.test_gcs_run import started_gcs

pytestmark = pytest.mark.integration
SPEEDUP = 30.0
TARGET_NE = (1500.0, 1500.0)
TABOO_RADIUS_M = 200.0
SCAN_RADIUS_M = 250.0
#: Two vehicles, a small area: the target is seen about 50 s into the mission (lockstep).
MISSION = f"""\
name: resume-test
origin: {{lat: 55.8721, lon: -4.2882}}
altitude_m: 1228.65
area: {{north_m: [0, 2000], east_m: [0, 2000]}}
swarm:
  size: 2
  entry: {{north_m: -300, east_m: -300}}
  spacing_m: 150
search:
  strategy: paper
  seed: 1
  taboo_radius_m: {TABOO_RADIUS_M:g}
  scan_radius_m: {SCAN_RADIUS_M:g}
  time_limit_s: 3600
world:
  targets:
    - {{north_m: {TARGET_NE[0]:g}, east_m: {TARGET_NE[1]:g}, radius_m: 250}}
  obstacles:
    - {{north_m: 3500, east_m: 3500, radius_m: 30}}
"""


def wait_for(
    path: Path, done: Callable[[list[dict[str, Any]]], bool], proc: subprocess.Popen[str]
) -> list[dict[str, Any]]:
    """The log's records once ``done`` holds for them (the station still running)."""
    deadline = time.monotonic() + 90.0
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        records = read_events(path)
        if done(records):
            return records
        time.sleep(0.05)
    raise AssertionError(f"not seen in time; last records {read_events(path)[-5:]}")


def sensor_times_s(tlog: list[tuple[float, bytes]]) -> dict[int, list[float]]:
    """Each vehicle's PRIMARY_SENSOR times in the packets of a tlog, seconds."""
    codec = Codec(GCS_SYSTEM_ID, GCS_COMPONENT_ID)
    times: dict[int, list[float]] = {}
    for _, packet in tlog:
        for msg in codec.decode_datagram(packet):
            if msg.get_msgId() == mavlink.MAVLINK_MSG_ID_PRIMARY_SENSOR:
                times.setdefault(msg.get_srcSystem(), []).append(msg.time_boot_ms / 1000.0)
    return times


def of(kind: str, records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in records if r["kind"] == kind]


def mid_search(records: list[dict[str, Any]]) -> bool:
    """Both vehicles in the area, flying search points there for 10 s: time to kill."""
    entered = of("EnteredArea", records)
    readings = of("SensorReading", records)
    return {r["vehicle_id"] for r in entered} == {1, 2} and readings[-1]["time_s"] >= max(
        r["now_s"] for r in entered
    ) + 10.0


def test_killed_station_resumes_the_search_and_pinpoints_the_target(tmp_path: Path) -> None:
    mission = write_mission(tmp_path, MISSION)
    out = tmp_path / "run"
    events = out / "events.jsonl"
    listen = f"{LOOPBACK}:{free_udp_port()}"
    first_args = ["serve", "--mission", str(mission), "--listen", listen, "--out", str(out)]
    with (
        started_gcs([*first_args, "--wait-s", "20"]) as first,
        FleetProcess.start(mission, ids=[1, 2], speedup=SPEEDUP, outs=[listen]),
    ):
        wait_for(events, mid_search, first)
        first.send_signal(signal.SIGKILL)
        first.wait()
        before = read_events(events)
        tlog_before, _ = read_tlog((out / "flight.tlog").read_bytes())
        assert not of("Pinpointed", before), "killed too late: the target was pinpointed"
        with started_gcs(
            ["serve", "--resume", str(out), "--listen", listen, "--wait-s", "20"]
        ) as second:
            wait_for(events, lambda records: bool(of("Pinpointed", records)), second)
            second.send_signal(signal.SIGTERM)
            _, stderr = second.communicate(timeout=30)
        assert second.returncode == 0, stderr[-2000:]
    after = read_events(events)

    # Nothing logged before the kill is lost, and no reading the station received
    # then is missing: each in flight.tlog between a vehicle's first and last reading
    # logged is logged (the tlog is written in 1 s batches, so it ends before the log).
    assert after[: len(before)] == before
    for sid, received_s in sensor_times_s(tlog_before).items():
        logged_s = [r["time_s"] for r in of("SensorReading", before) if r["system_id"] == sid]
        assert len(logged_s) > 20
        span = [t for t in received_s if logged_s[0] <= t <= logged_s[-1]]
        assert span and set(span) <= set(logged_s)
    resumed = after[len(before)]
    assert resumed["kind"] == "Resumed"
    assert resumed["records"] == len(before) and resumed["plans_diverged"] == 0
    rest = after[len(before) + 1 :]
    assert {r["system_id"] for r in of("MissionDownloaded", rest)} == {1, 2}
    assert all(r["result"] == "SUCCESS" for r in of("MissionDownloaded", rest))
    last_before = max(r["time_s"] for r in of("SensorReading", before))
    assert min(r["time_s"] for r in of("SensorReading", rest)) > last_before

    # Each vehicle goes on from the item its mission was flying to (the items before it
    # are behind it; an item the rebuilt plan no longer holds, from an upload the kill
    # cut short, is replaced; only a detour, which no PlanExtended lists, may be put
    # ahead of it, for a conflict the restarted probe calls), and no plan after the
    # restart ignores the ground searched before the kill: a new search point keeps the
    # taboo radius from every reading then (a sweep point: the scan radius).
    planned_ne = [
        [w["north_m"], w["east_m"]] for r in of("PlanExtended", after) for w in r["waypoints"]
    ]
    for held in of("MissionDownloaded", rest):
        sid = held["system_id"]
        (first_plan, *_) = [r for r in rest if r["kind"] == "PlanSent" and r["system_id"] == sid]
        assert first_plan["t_s"] >= held["t_s"]
        items, current = held["waypoints_ne"], held["current_seq"]
        sent = first_plan["waypoints_ne"]
        assert not [p for p in items[:current] if p in sent]
        if items[current] in sent:
            ahead = sent[: sent.index(items[current])]
            assert not [p for p in ahead if p in planned_ne or p in items], (sent, items)
    seen_ne = [(r["north_m"], r["east_m"]) for r in of("SensorReading", before)]
    new_points = [w for r in of("PlanExtended", rest) for w in r["waypoints"]]
    assert any(w["why"] == "search" for w in new_points)
    for w in new_points:
        clearance_m = {"search": TABOO_RADIUS_M, "sweep": SCAN_RADIUS_M}.get(w["why"])
        if clearance_m is not None:
            nearest_m = min(math.dist((w["north_m"], w["east_m"]), p) for p in seen_ne)
            assert nearest_m > clearance_m, (w, nearest_m)

    # The target is pinpointed, and the telemetry log went on after the kill.
    (pinned,) = of("Pinpointed", rest)
    assert math.dist((pinned["north_m"], pinned["east_m"]), TARGET_NE) <= 50.0
    tlog_after, torn = read_tlog((out / "flight.tlog").read_bytes())
    assert not torn and tlog_after[: len(tlog_before)] == tlog_before
    assert len(tlog_after) > len(tlog_before)


@pytest.mark.wall_clock_free
@pytest.mark.parametrize("bad", ["missing", "no events", "other mission"])
def test_resume_of_a_bad_folder_is_one_line_naming_it_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], bad: str
) -> None:
    mission = write_mission(tmp_path, MISSION)
    folder = tmp_path / "run"
    args = ["serve", "--resume", str(folder), "--listen", f"{LOOPBACK}:9"]
    if bad != "missing":
        folder.mkdir()
        (folder / "mission.yaml").write_bytes(mission.read_bytes())
    if bad == "other mission":
        (folder / "events.jsonl").write_text("")
        other = write_mission(tmp_path, MISSION.replace("seed: 1", "seed: 2"), "other.yaml")
        args += ["--mission", str(other)]
    assert main(args) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"gcs: --resume {folder}: ")
    assert {"missing": "no such folder", "no events": "events.jsonl"}.get(bad, "other.yaml") in line
    assert not (folder / "events.1.jsonl").exists()
