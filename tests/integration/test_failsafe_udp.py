"""Keep flying when things fail, over real loopback UDP with real processes.

- A station that goes quiet: the test is the GCS (``Link``, MAV_TYPE_GCS heartbeats),
  sets ``FS_GCS_ACTION`` 2 and a 2 s timeout over PARAM_SET, uploads a mission, then stops
  its heartbeats: the vehicle says so (STATUSTEXT) and flies back to its entry, and when
  the heartbeats return it says so and turns back to its mission.
- A vehicle process killed mid-search under ``gcs serve`` and started again on the same
  port: the station notices the reboot and plans for it again.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from protocol.dialect_module import mavlink
from protocol.links.udp import free_port_block
from protocol.mission_file import load_plan
from tests.fleet_process import LOOPBACK, FleetProcess, Link, free_udp_port, waypoint, write_mission
from tests.integration.test_gcs_run import started_gcs

pytestmark = pytest.mark.integration
m = mavlink
SPEEDUP = 20.0
#: Vehicle 1 of the near-target mission starts at the swarm entry (north, east), metres.
ENTRY_NE_M = (-300.0, -300.0)


def _set_param(link: Link, name: str, value: float) -> None:
    def send() -> None:
        link.send(m.MAVLink_param_set_message(1, 1, name.encode(), value, m.MAV_PARAM_TYPE_REAL32))

    link.wait(
        "PARAM_VALUE",
        lambda p: p.param_id == name and p.param_value == value,
        timeout_s=5.0,
        resend=send,
    )


def test_a_vehicle_whose_station_goes_quiet_flies_to_its_entry_and_resumes_when_it_returns(
    tmp_path: Path,
) -> None:
    mission = write_mission(tmp_path)
    origin = load_plan(str(mission)).origin
    with Link(0) as gcs:
        gcs_out = f"{LOOPBACK}:{gcs.sock.getsockname()[1]}"
        with FleetProcess.start(mission, n=1, speedup=SPEEDUP, outs=[gcs_out]) as fleet:
            gcs.dest = (LOOPBACK, fleet.port(1))
            gcs.hello()
            _set_param(gcs, "FS_GCS_TIMEOUT_S", 2.0)  # station-clock (wall) seconds
            _set_param(gcs, "FS_GCS_ACTION", 2.0)  # back to the entry
            home = gcs.wait("HOME_POSITION", timeout_s=5.0)
            assert origin.from_degE7(home.latitude, home.longitude) == pytest.approx(
                ENTRY_NE_M, abs=1.0
            )
            # Due north, well clear of the mission's obstacle (3500, 3500).
            far = [origin.to_degE7(6000.0, -300.0), origin.to_degE7(9000.0, -300.0)]
            items = [waypoint(1, seq, lat, lon) for seq, (lat, lon) in enumerate(far)]
            assert gcs.upload(1, items) == m.MAV_MISSION_ACCEPTED

            def from_entry_m(msg: Any) -> float:
                return math.dist(origin.from_degE7(msg.lat, msg.lon), ENTRY_NE_M)

            # Heard: it flies its mission, away from the entry.
            start_m = from_entry_m(gcs.wait("GLOBAL_POSITION_INT", resend=gcs.hello))
            gcs.wait(
                "GLOBAL_POSITION_INT",
                lambda p: from_entry_m(p) > start_m + 1000.0,
                timeout_s=10.0,
                resend=gcs.hello,
            )
            # Quiet: the failsafe after 2 s, told as CRITICAL, then the way back.
            quiet_s = time.monotonic()
            lost = gcs.wait("STATUSTEXT", lambda t: "GCS" in t.text, timeout_s=6.0)
            assert time.monotonic() - quiet_s > 1.0
            assert lost.severity == m.MAV_SEVERITY_CRITICAL
            assert lost.text == "GCS link lost: failsafe, returning to entry"
            assert gcs.wait("HEARTBEAT").system_status == m.MAV_STATE_CRITICAL
            farthest_m = max_seen(gcs, from_entry_m, 1.0)
            gcs.wait("GLOBAL_POSITION_INT", lambda p: from_entry_m(p) < farthest_m - 800.0, 15.0)
            paused = gcs.wait("MISSION_CURRENT")
            assert (paused.seq, paused.mission_state) == (0, m.MISSION_STATE_PAUSED)
            # Heard again: it says so and takes its mission up at item 0, away from the entry.
            back = gcs.wait("STATUSTEXT", lambda t: "GCS" in t.text, 5.0, resend=gcs.hello)
            assert (back.severity, back.text) == (
                m.MAV_SEVERITY_NOTICE,
                "GCS link regained: resuming mission",
            )
            gcs.wait("MISSION_CURRENT", lambda c: c.mission_state == m.MISSION_STATE_ACTIVE)
            nearest_m = min(from_entry_m(p) for p in positions(gcs, 1.0, gcs.hello))
            gcs.wait(
                "GLOBAL_POSITION_INT",
                lambda p: from_entry_m(p) > nearest_m + 500.0,
                timeout_s=15.0,
                resend=gcs.hello,
            )
            assert gcs.wait("HEARTBEAT", resend=gcs.hello).system_status == m.MAV_STATE_ACTIVE


def positions(link: Link, wall_s: float, resend: Callable[[], None] | None = None) -> list[Any]:
    """The GLOBAL_POSITION_INTs received over ``wall_s`` (``resend`` every 0.5 s)."""
    got: list[Any] = []
    deadline = time.monotonic() + wall_s
    while (left := deadline - time.monotonic()) > 0:
        if resend is not None:
            resend()
        got += [
            msg
            for _, msg in link.collect(min(left, 0.5))
            if msg.get_type() == "GLOBAL_POSITION_INT"
        ]
    assert got, f"no position in {wall_s} s"
    return got


def max_seen(link: Link, measure: Callable[[Any], float], wall_s: float) -> float:
    return max(measure(p) for p in positions(link, wall_s))


def _events(folder: Path) -> list[dict[str, Any]]:
    path = folder / "events.jsonl"
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.endswith("}")]


def _wait_for_event(
    folder: Path, pred: Callable[[dict[str, Any]], bool], timeout_s: float
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for event in _events(folder):
            if pred(event):
                return event
        time.sleep(0.1)
    raise AssertionError(f"no such event in {timeout_s} s: {_events(folder)[-20:]}")


def _plans_after(run: Path, system_id: int, t_s: float) -> list[list[list[float]]]:
    return [
        e["waypoints_ne"]
        for e in _events(run)
        if e["kind"] == "PlanSent" and e["system_id"] == system_id and e["t_s"] >= t_s
    ]


def test_a_vehicle_process_killed_and_started_again_mid_search_is_planned_for_again(
    tmp_path: Path,
) -> None:
    mission = write_mission(tmp_path)
    origin = load_plan(str(mission)).origin
    listen = f"{LOOPBACK}:{free_udp_port()}"
    run = tmp_path / "run"
    serve_args = ["serve", "--mission", str(mission), "--listen", listen, "--out", str(run)]
    # Two processes, vehicle 1 and vehicle 2 of one swarm, started side by side.
    fleet_args = [
        "--mission", str(mission), "--speedup", f"{SPEEDUP:g}", "--bind", LOOPBACK,
        "--base-port", str(free_port_block(2, LOOPBACK)), "--out", listen,
    ]  # fmt: skip
    with (
        started_gcs([*serve_args, "--wait-s", "30"]) as serve,
        FleetProcess.launch([*fleet_args, "--ids", "1"]) as first,
        FleetProcess.launch([*fleet_args, "--ids", "2"]) as second,
    ):
        first.wait_for_endpoints(60.0)  # imports take long on a busy machine
        second.wait_for_endpoints(60.0)
        # Vehicle 2 searching with a plan, a minute of mission time in; then killed and
        # started again on the same port, its clock back at 0.
        planned = _wait_for_event(
            run, lambda e: e["kind"] == "PlanSent" and e["system_id"] == 2, 20.0
        )
        _wait_for_event(run, lambda e: e["t_s"] > planned["t_s"] + 60.0, 10.0)
        second = second.restart(timeout_s=60.0)
        try:
            rebooted = _wait_for_event(
                run, lambda e: e["kind"] == "VehicleRebooted" and e["system_id"] == 2, 15.0
            )
            # The restarted vehicle comes to hold a plan the station sent after the reboot
            # (an upload that fails is retried).
            with Link(second.port(2), system_id=254) as other_gcs:
                other_gcs.hello()
                deadline = time.monotonic() + 15.0
                while True:
                    held = [origin.from_degE7(i.x, i.y) for i in other_gcs.download(2)]
                    if any(
                        len(plan) == len(held)
                        and all(math.dist(a, b) < 1.0 for a, b in zip(plan, held, strict=True))
                        for plan in _plans_after(run, 2, rebooted["t_s"])
                    ):
                        break
                    assert time.monotonic() < deadline, (held, _plans_after(run, 2, 0.0))
                    time.sleep(0.2)
        finally:
            second.close()
        assert serve.poll() is None, serve.communicate()[1][-2000:]
