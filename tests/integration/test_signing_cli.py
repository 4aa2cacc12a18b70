"""--signing-key-file on the command lines: keyed runs, refusals said once, keys never shown."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from protocol.signing import key_from_text
from tests.fleet_process import LOOPBACK, ROOT, FleetProcess, free_udp_port, write_mission
from tests.integration.test_gcs_run import (
    SPEEDUP,
    errors_m,
    run_gcs,
    started_gcs,
    stop_once_pinpointed,
)
from tests.mission_text import paper_variant

pytestmark = pytest.mark.integration
PASSPHRASE = "correct horse battery staple"


def key_file(folder: Path, text: str = PASSPHRASE + "\n", mode: int = 0o600) -> Path:
    path = folder / "fleet.key"
    path.write_text(text)
    path.chmod(mode)
    return path


def assert_no_key_in(*texts: str | bytes) -> None:
    secret = key_from_text(PASSPHRASE).secret
    for text in texts:
        data = text.encode() if isinstance(text, str) else text
        assert PASSPHRASE.encode() not in data
        assert secret.hex().encode() not in data and secret not in data


@pytest.mark.wall_clock_free
def test_a_keyed_lockstep_run_signs_everything_and_writes_the_key_nowhere(tmp_path: Path) -> None:
    out = tmp_path / "run"
    done = run_gcs(
        ["run", str(write_mission(tmp_path)), "--lockstep", "--out", str(out),
         "--signing-key-file", str(key_file(tmp_path))],
        240,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads((out / "report.json").read_text())
    signing = report["signing"]
    assert signing["signed"] > 100 and signing["refused_systems"] == {}
    assert signing["unsigned_refused"] == signing["bad_signature"] == signing["replayed"] == 0
    assert "signed=" in done.stderr and "warning" not in done.stderr
    tlog = (out / "flight.tlog").read_bytes()
    assert tlog
    assert_no_key_in(done.stdout, done.stderr, tlog, *(p.read_bytes() for p in out.iterdir()
                                                      if p.is_file()))  # fmt: skip


def test_a_keyed_station_refuses_an_unkeyed_fleet_says_so_once_and_exits_1(
    tmp_path: Path,
) -> None:
    mission = write_mission(tmp_path)
    listen = f"{LOOPBACK}:{free_udp_port()}"
    out = tmp_path / "run"
    with (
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
                "3",
                "--signing-key-file",
                str(key_file(tmp_path)),
            ]
        ) as serve,  # fmt: skip
        FleetProcess.start(mission, n=2, speedup=10, outs=[listen]),
    ):
        stdout, stderr = serve.communicate(timeout=60)
    assert serve.returncode == 1, stderr[-2000:]
    last = stderr.strip().splitlines()[-1]
    assert (
        last.startswith("gcs: no vehicle heard")
        and "unsigned messages from system 1 refused" in last
    )
    for sid in (1, 2):
        notice = f"unsigned messages from system {sid} refused"
        # Once in the status lines (the last line, the error, repeats it as the reason).
        assert sum(notice in line for line in stderr.splitlines()[:-1]) == 1, stderr
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    refused = [e for e in events if e["kind"] == "SigningRefused"]
    assert sorted(e["system_id"] for e in refused) == [1, 2]
    assert {e["message"] for e in refused} == {
        "unsigned messages from system 1 refused", "unsigned messages from system 2 refused"
    }  # fmt: skip
    assert not [e for e in events if e["kind"] == "VehicleDiscovered"]
    assert_no_key_in(stdout, stderr, (out / "events.jsonl").read_text())


@pytest.mark.wall_clock_free
@pytest.mark.parametrize("command", ["gcs-run", "gcs-serve", "simfleet-up", "gcs-campaign"])
def test_an_unusable_key_file_is_one_line_naming_it_exit_2(tmp_path: Path, command: str) -> None:
    mission = str(write_mission(tmp_path))
    bad = key_file(tmp_path, " \n")
    args = {
        "gcs-run": ["-m", "gcs", "run", mission, "--lockstep"],
        "gcs-serve": ["-m", "gcs", "serve", "--mission", mission, "--listen", "127.0.0.1:9"],
        "simfleet-up": ["-m", "simfleet", "up", "--mission", mission, "--quiet"],
        "gcs-campaign": ["-m", "gcs", "campaign", mission, "--runs", "1",
                         "--out", str(tmp_path / "c")],
    }[command]  # fmt: skip
    for path in (bad, tmp_path / "missing.key"):
        done = subprocess.run(
            [sys.executable, *args, "--signing-key-file", str(path)],
            cwd=ROOT, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL,
        )  # fmt: skip
        assert done.returncode == 2, done.stderr
        (line,) = done.stderr.strip().splitlines()
        assert "--signing-key-file" in line and str(path) in line


@pytest.mark.wall_clock_free
def test_a_key_file_others_may_read_is_warned_about(tmp_path: Path) -> None:
    path = key_file(tmp_path, mode=0o644)
    done = run_gcs(
        ["campaign", str(write_mission(tmp_path)), "--runs", "1", "--workers", "1",
         "--out", str(tmp_path / "c"), "--signing-key-file", str(path)],
        240,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"gcs: warning: {path}: the signing key file is readable by other users" in done.stderr
    assert_no_key_in(done.stdout, done.stderr)


def serve_against_fleet(tmp_path: Path, serve_key: bool, fleet_key: bool) -> tuple[int, str, Path]:
    """``gcs serve`` (default --wait-s) against a 2-vehicle fleet, keyed as told."""
    mission = write_mission(tmp_path)
    listen = f"{LOOPBACK}:{free_udp_port()}"
    out = tmp_path / "run"
    key = ["--signing-key-file", str(key_file(tmp_path))]
    extra = key if fleet_key else []
    with (
        started_gcs(
            [
                "serve",
                "--mission",
                str(mission),
                "--listen",
                listen,
                "--out",
                str(out),
                *(key if serve_key else []),
            ]
        ) as serve,  # fmt: skip
        FleetProcess.start(mission, n=2, speedup=10, outs=[listen], extra=extra),
    ):
        _, stderr = serve.communicate(timeout=120)
    return serve.returncode, stderr, out


def test_a_keyed_station_ends_a_run_with_an_unkeyed_fleet_with_the_reason(
    tmp_path: Path,
) -> None:
    status, stderr, out = serve_against_fleet(tmp_path, serve_key=True, fleet_key=False)
    assert status == 1, stderr[-2000:]
    last = stderr.strip().splitlines()[-1]
    assert last.startswith("gcs: the run ended early (signing mismatch): "), last
    assert "unsigned messages from system 1 refused" in last
    report = json.loads((out / "report.json").read_text())
    assert report["end_reason"] == "signing mismatch" and report["vehicles"] == []
    assert report["signing"]["unsigned_heard"] > 0
    assert set(report["signing"]["refused_systems"]) == {"1", "2"}


def test_an_unkeyed_station_ends_a_run_with_a_keyed_fleet_with_the_reason(
    tmp_path: Path,
) -> None:
    status, stderr, out = serve_against_fleet(tmp_path, serve_key=False, fleet_key=True)
    assert status == 1, stderr[-2000:]
    last = stderr.strip().splitlines()[-1]
    assert last.startswith("gcs: the run ended early (signing mismatch): "), last
    assert "system 1 signs its messages and this station has no key" in last
    report = json.loads((out / "report.json").read_text())
    assert report["end_reason"] == "signing mismatch" and report["signing"] is None


def test_gcs_run_with_a_key_pinpoints_the_paper_target_over_udp(tmp_path: Path) -> None:
    # The paper's mission, stopped once the target is pinpointed: after every vehicle's
    # uploads and the pinpointers' passes, all signed (flying on to full coverage would
    # add nothing signed that was not signed before). Over UDP the timing draws the
    # search's path as a seed does: `paper` pinpoints by 600 s in 99 seeds of 100 in
    # lockstep, and beside a busy core its uploads wait longer (one run detected at 192 s
    # and pinpointed at 420 s), so the run may go on to 900 s.
    mission = write_mission(tmp_path, paper_variant(time_limit_s=900))
    out = tmp_path / "run"
    with started_gcs(
        ["run", str(mission), "--out", str(out), "--speedup", f"{SPEEDUP:g}",
         "--signing-key-file", str(key_file(tmp_path))]
    ) as gcs:  # fmt: skip
        stdout, stderr = stop_once_pinpointed(gcs, out, 1, 240)
    assert gcs.returncode == 0, stderr[-2000:]
    report = json.loads((out / "report.json").read_text())
    truth = json.loads((out / "truth.json").read_text())
    assert report["end_reason"] == "interrupted", report["end_reason"]
    assert max(errors_m(report, truth)) <= 50.0
    signing = report["signing"]
    assert signing["signed"] > 1000 and signing["refused_systems"] == {}
    assert_no_key_in(stdout, stderr, (out / "events.jsonl").read_bytes(),
                     (out / "flight.tlog").read_bytes())  # fmt: skip
