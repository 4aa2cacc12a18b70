"""The whole system end to end over real loopback UDP: GCS and fleet as processes.

`gcs run` starts `simfleet up` as a child and searches blind; the score is
checked against the simulator's truth.json. The lost-vehicle case splits the
swarm over two fleet processes and stops one of them mid-search under a
`gcs serve` process.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from gcs.cli import main
from gcs.run_log import read_events
from tests.fleet_process import (
    LOOPBACK,
    NEAR_TARGET_MISSION,
    ROOT,
    FleetProcess,
    free_udp_port,
    write_mission,
)
from tests.mission_text import paper_variant

pytestmark = pytest.mark.integration
SPEEDUP = 30.0


def run_gcs(args: list[str], timeout_s: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gcs", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        stdin=subprocess.DEVNULL,
    )


def load(folder: Path, name: str) -> Any:
    return json.loads((folder / name).read_text())


def errors_m(report: dict[str, Any], truth: dict[str, Any]) -> list[float]:
    """For each true target, the distance to the nearest pinpointed estimate."""
    pinned = [t for t in report["targets"] if t["pinpointed_s"] is not None]
    return [
        min(
            (math.hypot(t["north_m"] - e["north_m"], t["east_m"] - e["east_m"]) for e in pinned),
            default=math.inf,
        )
        for t in truth["targets"]
    ]


def assert_no_collision(truth: dict[str, Any]) -> None:
    clearances = truth["min_obstacle_clearance_m"]
    assert clearances and all(c >= 0.0 for c in clearances.values()), clearances


def test_gcs_run_paper_mission_pinpoints_the_target_within_50_m_and_hits_nothing(
    tmp_path: Path,
) -> None:
    done = run_gcs(
        ["run", "missions/paper.yaml", "--out", str(tmp_path), "--speedup", f"{SPEEDUP:g}"], 240
    )
    assert done.returncode == 0, done.stderr[-2000:]
    report, truth = load(tmp_path, "report.json"), load(tmp_path, "truth.json")
    assert report["complete"], report
    assert max(errors_m(report, truth)) <= 50.0
    assert_no_collision(truth)
    assert "error" in done.stdout and "true target 1" in done.stdout
    for name in ("events.jsonl", "paths.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert set(report["waypoints_sent"]) == {"1", "2", "3", "4"}


def test_gcs_run_two_target_mission_pinpoints_both(tmp_path: Path) -> None:
    # Stopped once both are pinpointed (at 158 and 289 s of the 1080 s in lockstep).
    with started_gcs(
        ["run", "missions/two-targets.yaml", "--out", str(tmp_path), "--speedup", f"{SPEEDUP:g}"]
    ) as gcs:
        _, stderr = stop_once_pinpointed(gcs, tmp_path, 2, 240)
    assert gcs.returncode == 0, stderr[-2000:]
    report, truth = load(tmp_path, "report.json"), load(tmp_path, "truth.json")
    assert len(truth["targets"]) == 2
    assert max(errors_m(report, truth)) <= 50.0
    assert_no_collision(truth)


def test_stopping_one_vehicle_mid_search_still_completes_the_mission(tmp_path: Path) -> None:
    gcs_port = free_udp_port()
    out = f"{LOOPBACK}:{gcs_port}"
    mission = ROOT / "missions" / "paper.yaml"
    with (
        started_gcs(
            [
                "serve",
                "--mission",
                str(mission),
                "--listen",
                out,
                "--out",
                str(tmp_path),
                "--wait-s",
                "30",
            ]
        ) as serve,  # fmt: skip
        FleetProcess.start(mission, ids=[1, 2, 3], speedup=SPEEDUP, outs=[out]),
        FleetProcess.start(mission, ids=[4], speedup=SPEEDUP, outs=[out]) as lone,
    ):
        # Let the search run (about 60 s of mission time), then stop vehicle 4 for good.
        time.sleep(60.0 / SPEEDUP + 4.0)
        assert lone.stop(signal.SIGTERM) == 0
        _, stderr = serve.communicate(timeout=240)
    assert serve.returncode == 0, stderr[-2000:]
    report = load(tmp_path, "report.json")
    assert report["complete"], report
    target = load(tmp_path, "report.json")["targets"][0]
    assert math.hypot(target["north_m"] - 2600, target["east_m"] - 2900) <= 50.0
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    lost = [e for e in events if e["kind"] == "VehicleLost"]
    assert {e["system_id"] for e in lost} == {4}
    # Vehicle 4's role went to the others: no plan was sent to it after it was lost.
    lost_at = lost[-1]["t_s"]
    assert not [
        e for e in events if e["kind"] == "PlanSent" and e["system_id"] == 4 and e["t_s"] > lost_at
    ]


PAPER = str(ROOT / "missions" / "paper.yaml")


@pytest.mark.wall_clock_free
@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["run", PAPER, "--lockstep", "--seed", "-1"], "--seed"),
        # (Each with a second bad option, so that code taking the first value stops there.)
        (["run", PAPER, "--speedup", "inf", "--seed", "1"], "--speedup"),
        (["serve", "--mission", PAPER, "--wait-s", "nan", "--listen", "nowhere"], "--wait-s"),
        (["run", PAPER, "--link-loss", "2", "--http", "nowhere"], "--link-loss"),
        (["run", PAPER, "--lockstep", "--link-jitter-ms", "-1", "--http", "x"], "--link-jitter-ms"),
    ],
)
def test_bad_numbers_on_the_command_line_are_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], option: str
) -> None:
    # A negative seed crashed the run with a traceback; a NaN wait never ended.
    assert main([*args, "--out", str(tmp_path)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"gcs: {option}: ")


@contextmanager
def started_gcs(args: list[str]) -> Iterator[subprocess.Popen[str]]:
    """``python -m gcs ARGS`` with its output piped; killed at exit if still running."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs", *args],
        cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def stop_once_pinpointed(
    gcs: subprocess.Popen[str], folder: Path, count: int, timeout_s: float
) -> tuple[str, str]:
    """Interrupt a running station once `count` targets are pinpointed in its run folder
    (its stdout and stderr): what the run is checked for is done by then, and flying on
    to full coverage would only lengthen the real-time worker's queue."""
    deadline = time.monotonic() + timeout_s
    # The events written so far: a line torn by the writer is left out.
    while sum(e["kind"] == "Pinpointed" for e in read_events(folder / "events.jsonl")) < count:
        assert gcs.poll() is None, gcs.communicate()[1][-2000:]
        assert time.monotonic() < deadline, f"{count} not pinpointed in {timeout_s:g} s"
        time.sleep(0.2)
    gcs.send_signal(signal.SIGINT)  # the run folder is written on the way out
    return gcs.communicate(timeout=60)


def fleet_child(gcs: subprocess.Popen[str], timeout_s: float = 30.0) -> int:
    """The pid of the `simfleet up` process `gcs run` started."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        children = Path(f"/proc/{gcs.pid}/task/{gcs.pid}/children").read_text().split()
        for pid in children:
            if "simfleet" in Path(f"/proc/{pid}/cmdline").read_text():
                return int(pid)
        time.sleep(0.05)
    raise AssertionError("gcs run started no fleet process")


def last_line(text: str) -> str:
    return [line for line in text.splitlines() if line.strip()][-1]


@pytest.mark.wall_clock_free
@pytest.mark.parametrize(
    "setting", ["pinpointers: 0", "acceptance_radius_m: 5", "scan_radius_m: 3000"]
)
def test_gcs_run_refuses_what_the_vehicles_cannot_take_in_one_line(
    tmp_path: Path, setting: str
) -> None:
    # These crashed the fleet process with a traceback; gcs run then waited 60 s and died.
    text = NEAR_TARGET_MISSION.replace("  seed: 1\n", f"  seed: 1\n  {setting}\n")
    mission = write_mission(tmp_path, text)
    done = run_gcs(["run", str(mission), "--out", str(tmp_path / "run")], 120)
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert done.stderr.startswith(f"gcs: {mission}: search.{setting.split(':')[0]}: ")


def test_gcs_run_notices_a_fleet_that_died_at_start(tmp_path: Path) -> None:
    with started_gcs(
        ["run", "missions/paper.yaml", "--out", str(tmp_path), "--speedup", "30"]
    ) as gcs:
        os.kill(fleet_child(gcs), signal.SIGKILL)
        _, stderr = gcs.communicate(timeout=120)
    assert gcs.returncode == 1, stderr[-2000:]
    assert "Traceback" not in stderr
    assert last_line(stderr) == (
        "gcs: the fleet process exited with status -9 before any vehicle was heard"
    )


def test_gcs_run_whose_fleet_dies_mid_search_writes_what_it_knows(tmp_path: Path) -> None:
    with started_gcs(
        ["run", "missions/paper.yaml", "--out", str(tmp_path), "--speedup", "30"]
    ) as gcs:
        child = fleet_child(gcs)
        assert gcs.stderr is not None
        for line in gcs.stderr:
            if "vehicles=4/4" in line:
                break
        os.kill(child, signal.SIGKILL)
        stdout, stderr = gcs.communicate(timeout=120)
    assert gcs.returncode == 1, stderr[-2000:]
    assert "Traceback" not in stderr
    assert "the run ended early (fleet exited)" in last_line(stderr)
    report = load(tmp_path, "report.json")
    assert report["end_reason"] == "fleet exited" and not report["complete"]
    assert set(report["vehicles"]) == {1, 2, 3, 4}
    assert (tmp_path / "paths.png").stat().st_size > 0
    assert "no truth.json" in stdout


def test_gcs_serve_writes_report_and_paths_when_the_whole_fleet_goes_silent(
    tmp_path: Path,
) -> None:
    mission = write_mission(tmp_path)
    listen = f"{LOOPBACK}:{free_udp_port()}"
    out = tmp_path / "run"
    # The fleet first: the station gives up after 2 s without a vehicle, less than a
    # fleet process takes to start on a loaded machine.
    with (
        FleetProcess.start(mission, n=2, speedup=SPEEDUP, outs=[listen]) as fleet,
        started_gcs(
            [
                "serve",
                "--mission",
                str(mission),
                "--listen",
                listen,
                "--out",
                str(out),
                "--wait-s",
                "2",
            ]
        ) as serve,  # fmt: skip
    ):
        assert serve.stderr is not None
        before: list[str] = []
        for line in serve.stderr:
            before.append(line)
            if "vehicles=2/2" in line:
                break
        assert before and "vehicles=2/2" in before[-1], "".join(before)[-2000:]
        assert fleet.stop() == 0
        _, stderr = serve.communicate(timeout=60)
    assert serve.returncode == 1, stderr[-2000:]
    assert "the run ended early (fleet silent)" in last_line(stderr)
    report = load(out, "report.json")
    assert report["end_reason"] == "fleet silent" and not report["complete"]
    assert report["vehicles"] == [1, 2]
    assert (out / "paths.png").stat().st_size > 0
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assert events[-1]["kind"] == "MissionEnded" and events[-1]["reason"] == "fleet silent"


def test_gcs_run_adaptive_search_on_the_paper_mission_pinpoints_the_target(
    tmp_path: Path,
) -> None:
    """`search.strategy: adaptive` over real UDP: the fleet as a process, the paper's set-up
    cut to 400 s (the lockstep run of seed 1 detects at 79 s and pinpoints at 166 s). The
    station works the start's plans out while it is built, before it starts the fleet
    (about 9 s here): when it planned with the fleet flying, runs beside busy cores
    pinpointed at 200 to 308 s or not by 400 s. At speedup 10 beside one and two busy
    cores it pinpointed at 167 to 236 s (four runs; at speedup 5, 166 s, in twice the
    wall time). The run is stopped once the target is pinpointed."""
    mission = write_mission(tmp_path, paper_variant(strategy="adaptive", time_limit_s=400))
    out = tmp_path / "run"
    with started_gcs(["run", str(mission), "--out", str(out), "--speedup", "10"]) as gcs:
        _, stderr = stop_once_pinpointed(gcs, out, 1, 240)
    assert gcs.returncode == 0, stderr[-2000:]
    report, truth = load(out, "report.json"), load(out, "truth.json")
    assert report["strategy"] == "adaptive"
    assert max(errors_m(report, truth)) <= 50.0
    assert truth["min_vehicle_separation_m"] > 100.0
    assert_no_collision(truth)
