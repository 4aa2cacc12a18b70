"""``gcs replay``: a run rebuilt from its logs ends where the station ended; a folder without a
log is a one-line error; a torn log replays up to the tear and says so."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from gcs.fleet_view import StatusText
from gcs.launcher import run_lockstep
from gcs.replay import Replay, ReplayError
from gcs.run_log import event_record
from gcs.tlog import TLOG_NAME, read_tlog
from protocol.mission_file import load_mission
from tests.fleet_process import ROOT
from tests.mission_text import paper_variant


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    mission = replace(mission, search=replace(mission.search, time_limit_s=300.0))
    out = tmp_path_factory.mktemp("replay") / "run"
    run_lockstep(mission, out, plot=False)
    return out


def test_replay_ends_with_what_the_station_reported(run_dir: Path) -> None:
    report = json.loads((run_dir / "report.json").read_text())
    replay = Replay(run_dir)
    last = json.loads(replay.state())
    assert not replay.torn
    assert last["mission_time_s"] == pytest.approx(report["sim_time_s"], abs=1.0)
    # The searched ground follows the search's own raster law: the same coverage.
    assert last["coverage_fraction"] == pytest.approx(report["coverage_fraction"], abs=0.01)
    assert [(t["north_m"], t["east_m"]) for t in last["targets"]] == [
        (t["north_m"], t["east_m"]) for t in report["targets"]
    ]
    assert [t["pinpointed"] for t in last["targets"]] == [
        t["pinpointed_s"] is not None for t in report["targets"]
    ]
    assert json.loads(replay.info())["truth"]["targets"][0]["north_m"] == 2600.0


def test_replay_snapshots_run_forward_in_mission_time(run_dir: Path) -> None:
    replay = Replay(run_dir)
    times = [json.loads(replay.state(t))["mission_time_s"] for t in range(0, 300, 25)]
    assert times == sorted(times) and times[0] < 1.0 and times[-1] > 270.0


def gcs_replay(folder: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gcs", "replay", str(folder), "--http", "127.0.0.1:0"],
        cwd=ROOT, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL,
    )  # fmt: skip


def test_replay_of_a_folder_without_a_log_is_a_one_line_error(
    run_dir: Path, tmp_path: Path
) -> None:
    folder = tmp_path / "nolog"
    shutil.copytree(run_dir, folder)
    (folder / TLOG_NAME).unlink()
    done = gcs_replay(folder)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and TLOG_NAME in done.stderr, done.stderr
    with pytest.raises(ReplayError):
        Replay(tmp_path / "missing")


def test_a_torn_log_replays_up_to_the_tear_and_says_so(run_dir: Path, tmp_path: Path) -> None:
    folder = tmp_path / "torn"
    shutil.copytree(run_dir, folder)
    data = (folder / TLOG_NAME).read_bytes()
    records, _ = read_tlog(data)
    half = sum(8 + len(p) for _, p in records[: len(records) // 2])
    (folder / TLOG_NAME).write_bytes(data[: half + 11])
    replay = Replay(folder)
    assert replay.torn and json.loads(replay.info())["torn"]
    assert "torn" in replay.summary()
    assert 100.0 < replay.end_s < 250.0


def test_a_campaign_run_folder_holds_a_whole_tlog_and_replays(tmp_path: Path) -> None:
    mission_file = tmp_path / "short.yaml"
    mission_file.write_text(paper_variant(time_limit_s=60))
    out = tmp_path / "campaign"
    done = subprocess.run(
        [sys.executable, "-m", "gcs", "campaign", str(mission_file), "--runs", "1",
         "--workers", "1", "--out", str(out), "--run-folders"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    (folder,) = (out / "runs").iterdir()
    records, torn = read_tlog((folder / TLOG_NAME).read_bytes())
    assert records and not torn
    # The folder has no mission.yaml of its own: the campaign's is used.
    assert Replay(folder).end_s == pytest.approx(60.0, abs=1.0)


def test_statustext_events_in_the_log_replay_in_the_feed_by_mission_time(
    run_dir: Path, tmp_path: Path
) -> None:
    folder = tmp_path / "texts"
    shutil.copytree(run_dir, folder)
    events = folder / "events.jsonl"
    lines = events.read_text().splitlines()
    said = event_record(100.0, StatusText(2, 100.0, 2, "CRITICAL", "GCS link lost: failsafe"))
    at = next(i for i, line in enumerate(lines) if json.loads(line)["t_s"] > 100.0)
    events.write_text("\n".join([*lines[:at], json.dumps(said), *lines[at:]]) + "\n")
    replay = Replay(folder)
    assert said in json.loads(replay.feed(150.0))
    assert said not in json.loads(replay.feed(99.0))
