"""``/api/state``: the contract (fields, types, units) on a lockstep run, and that the view
changes nothing (a lockstep run with ``--http`` writes the same files as one without)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
import urllib.request
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from gcs.launcher import fly_lockstep
from gcs.layers import layer_offset_m
from gcs.run_log import event_record
from gcs.web.live import LiveView
from gcs.web.server import ViewServer
from protocol.mission_file import load_mission
from tests.fleet_process import ROOT
from tests.mission_text import mission_variant

#: Mission time of the snapshot the tests read, seconds: the paper mission's target is
#: pinpointed before it.
SNAPSHOT_S = 400.0
VEHICLE_FIELDS = {
    "system_id": int,
    "online": bool,
    "last_heard_s": float,
    "lat_deg": float,
    "lon_deg": float,
    "north_m": float,
    "east_m": float,
    "alt_m": float,
    "heading_deg": float,
    "speed_mps": float,
    "role": str,
    "mission_item": int,
    "waypoints": list,
    "alert": (str, type(None)),
}
TARGET_FIELDS = {
    "north_m": float,
    "east_m": float,
    "sigma_m": float,
    "pinpointed": bool,
    "first_detected_s": float,
}


def get(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=10) as response:
        return json.load(response)


def is_a(value: Any, kind: Any) -> bool:
    if kind is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    return isinstance(value, kind) and not (kind is int and isinstance(value, bool))


@pytest.fixture(scope="module")
def served() -> tuple[dict[str, Any], list[dict[str, Any]], Any]:
    """``/api/state`` of the paper mission SNAPSHOT_S in (its target pinpointed at 332 s)."""
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    mission = replace(mission, search=replace(mission.search, time_limit_s=SNAPSHOT_S))
    logged: list[tuple[float, Any]] = []
    flight = fly_lockstep(mission, on_event=lambda t, e: logged.append((t, e)))
    live = LiveView(flight.station)
    for t_s, event in logged:
        live.on_event(t_s, event)
    server = ViewServer(live, ("127.0.0.1", 0)).start()
    try:
        live.publish(force=True)
        state = get(server.url + "api/state")
    finally:
        server.close()
    return state, [event_record(t, e) for t, e in logged], mission


def test_api_state_has_every_field_with_its_type(served: Any) -> None:
    state, _, mission = served
    assert set(state) == {
        "mission", "mission_time_s", "mode", "coverage_fraction", "complete", "vehicles",
        "targets", "area", "events",
    }  # fmt: skip
    assert state["mission"] == mission.name
    assert state["mode"] in {"migration", "search", "pinpoint", "complete"}
    assert isinstance(state["complete"], bool)
    assert 0.0 < state["coverage_fraction"] <= 1.0
    assert state["area"] == {
        "north_m": list(mission.area.north_m),
        "east_m": list(mission.area.east_m),
    }
    assert [v["system_id"] for v in state["vehicles"]] == [1, 2, 3, 4]
    for vehicle in state["vehicles"]:
        assert set(vehicle) == set(VEHICLE_FIELDS)
        for name, kind in VEHICLE_FIELDS.items():
            assert is_a(vehicle[name], kind), (name, vehicle[name])
        for point in vehicle["waypoints"]:
            assert set(point) == {"north_m", "east_m"}
    assert state["targets"]
    for target in state["targets"]:
        assert set(target) == set(TARGET_FIELDS)
        for name, kind in TARGET_FIELDS.items():
            assert is_a(target[name], kind), (name, target[name])


def test_api_state_units_agree_with_the_mission(served: Any) -> None:
    state, _, mission = served
    assert state["mission_time_s"] == pytest.approx(SNAPSHOT_S, abs=1.0)
    for vehicle in state["vehicles"]:
        lat_deg, lon_deg = mission.origin.to_geodetic(vehicle["north_m"], vehicle["east_m"])
        assert vehicle["lat_deg"] == pytest.approx(lat_deg, abs=1e-6)
        assert vehicle["lon_deg"] == pytest.approx(lon_deg, abs=1e-6)
        # Each vehicle flies its own altitude layer about the mission altitude.
        layer_m = mission.altitude_m + layer_offset_m(vehicle["system_id"], mission.swarm.size)
        assert vehicle["alt_m"] == pytest.approx(layer_m, abs=20.0)
        assert vehicle["speed_mps"] == pytest.approx(42.08, abs=3.0)  # trim speed
        assert 0.0 <= vehicle["heading_deg"] < 360.0
        assert vehicle["online"] and 0.0 <= vehicle["last_heard_s"] <= 3.0
    target = state["targets"][0]
    assert math.hypot(target["north_m"] - 2600.0, target["east_m"] - 2900.0) < 50.0
    assert target["pinpointed"] and 0.0 < target["first_detected_s"] < SNAPSHOT_S


def test_api_state_events_are_the_newest_50_of_events_jsonl(served: Any) -> None:
    state, records, _ = served
    assert state["events"] == json.loads(json.dumps(records[-50:]))


def gcs_run_lockstep(mission: Path, out: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "gcs", "run", str(mission), "--lockstep", "--out", str(out),
         *extra],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip


def test_a_lockstep_run_with_the_view_writes_the_same_report_and_events(tmp_path: Path) -> None:
    # The two-target mission's first 400 s: both targets detected, one pinpointed.
    mission = tmp_path / "two-targets.yaml"
    mission.write_text(mission_variant(ROOT / "missions" / "two-targets.yaml", time_limit_s=400))
    plain = gcs_run_lockstep(mission, tmp_path / "plain")
    assert plain.wait(300) == 0
    viewed = gcs_run_lockstep(mission, tmp_path / "viewed", "--http", "127.0.0.1:0")
    assert viewed.stdout is not None
    first = viewed.stdout.readline()
    assert first.startswith("view: http://127.0.0.1:")
    url = first.split()[1]
    times = set()
    try:
        while viewed.poll() is None:
            try:
                times.add(get(url + "api/state")["mission_time_s"])
            except OSError:
                break  # the run ended: the server is gone
            time.sleep(0.05)  # as a browser polls; back to back, the reads slow the run
    finally:
        viewed.stdout.read()
        assert viewed.wait(300) == 0
    assert len(times) >= 2  # the view was read while the mission flew
    for name in ("events.jsonl", "flight.tlog"):
        assert (tmp_path / "plain" / name).read_bytes() == (tmp_path / "viewed" / name).read_bytes()
    reports = [json.loads((tmp_path / d / "report.json").read_text()) for d in ("plain", "viewed")]
    for report in reports:
        del report["wall_time_s"]  # the only wall-clock field
    assert reports[0] == reports[1]
