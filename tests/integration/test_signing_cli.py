"""--signing-key-file on the command lines: keyed runs, refusals said once, keys never shown."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from protocol.signing import key_from_text
from tests.fleet_process import LOOPBACK, ROOT, FleetProcess, free_udp_port, write_mission
from tests.integration.test_gcs_run import run_gcs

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
    serve = subprocess.Popen(
        [sys.executable, "-m", "gcs", "serve", "--mission", str(mission), "--listen", listen,
         "--out", str(out), "--wait-s", "3", "--signing-key-file", str(key_file(tmp_path))],
        cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    fleet = None
    try:
        fleet = FleetProcess.start(mission, n=2, speedup=10, outs=[listen])
        stdout, stderr = serve.communicate(timeout=60)
    finally:
        if fleet is not None:
            fleet.close()
        if serve.poll() is None:
            serve.kill()
            serve.wait()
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
