"""Two `simfleet up --ids 1` processes sending to one `gcs serve`: the clash is noticed."""

from __future__ import annotations

import json
import signal
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from tests.fleet_process import LOOPBACK, ROOT, FleetProcess, free_udp_port
from tests.integration.test_gcs_run import started_gcs

pytestmark = pytest.mark.integration
MISSION = ROOT / "missions" / "paper.yaml"
SPEEDUP = 10.0


def events_of(folder: Path) -> list[dict[str, Any]]:
    path = folder / "events.jsonl"
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    return [json.loads(line) for line in lines[:-1] if line]  # the last may be half written


def wait_for(folder: Path, timeout_s: float, seen: Any) -> list[dict[str, Any]]:
    """The events once ``seen(events)`` holds; fails after ``timeout_s`` wall seconds."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        events = events_of(folder)
        if seen(events):
            return events
        time.sleep(0.2)
    decisions = [e for e in events_of(folder) if e["kind"] != "SensorReading"]
    raise AssertionError(f"not seen in {timeout_s} s; the last decisions: {decisions[-20:]}")


def index_of(events: list[dict[str, Any]], kind: str) -> int | None:
    """Where the first event of ``kind`` is in the log, or None."""
    return next((i for i, e in enumerate(events) if e["kind"] == kind), None)


def plans_in(events: list[dict[str, Any]]) -> set[int]:
    """The vehicles sent a plan in ``events``."""
    return {e["system_id"] for e in events if e["kind"] == "PlanSent"}


def test_two_vehicles_as_system_1_are_reported_not_dispatched_and_the_swarm_searches_on(
    tmp_path: Path,
) -> None:
    listen = f"{LOOPBACK}:{free_udp_port()}"
    out = tmp_path / "run"
    with (
        started_gcs(
            [
                "serve",
                "--mission",
                str(MISSION),
                "--listen",
                listen,
                "--out",
                str(out),
                "--wait-s",
                "60",
            ]
        ) as serve,  # fmt: skip
        ThreadPoolExecutor(3) as pool,
    ):
        starts = [
            pool.submit(
                FleetProcess.start, MISSION, ids=ids, speedup=SPEEDUP, outs=[listen], timeout_s=90
            )
            for ids in ([2, 3, 4], [1], [1])
        ]
        fleets = [start.result() for start in starts]
        started_s = time.monotonic()  # the station's clock too (CLOCK_MONOTONIC)
        try:
            # Both vehicles 1 answer the station's AUTOPILOT_VERSION request, with their uids.
            events = wait_for(out, 10, lambda ev: index_of(ev, "SystemIdClash") is not None)
            at = index_of(events, "SystemIdClash")
            assert at is not None
            clash = events[at]
            assert clash["system_id"] == 1 and clash["now_s"] - started_s <= 10.0
            assert clash["evidence"][0].startswith("uids ") and len(clash["addresses"]) == 2
            # The others go on being sent plans; system 1 is sent none. A vehicle is sent
            # one as it reaches its waypoint, up to 105 s of mission time after the clash
            # (10.5 s at speedup 10, more on a host too slow for the fleet to keep 10x:
            # 10 s failed so in CI), so the wait is for 30 s.
            wait_for(out, 30, lambda ev: plans_in(ev[at:]) >= {2, 3, 4})
            # One of the two goes away: 10 s later the clash ends and 1 is tasked again.
            fleets[2].stop(signal.SIGTERM)
            events = wait_for(out, 15, lambda ev: index_of(ev, "SystemIdClashEnded") is not None)
            end = index_of(events, "SystemIdClashEnded")
            assert end is not None and 1 not in plans_in(events[at:end])
            wait_for(out, 30, lambda ev: 1 in plans_in(ev[end:]))
            serve.send_signal(signal.SIGINT)
            _, stderr = serve.communicate(timeout=30)
        finally:
            for fleet in fleets:
                fleet.close()
    assert serve.returncode == 0, stderr[-2000:]
    assert "WARNING system id 1 clash: uids " in stderr
    report = json.loads((out / "report.json").read_text())
    (record,) = report["id_clashes"]
    assert record["system_id"] == 1 and record["ended_s"] is not None
    assert record["evidence"] == clash["evidence"]
