"""MAVProxy against `simfleet up`, driven through its standard input.

``mavproxy.py --master udpout:127.0.0.1:<port>`` with only the wp, param and
cmdlong modules (no map, console or FTP module) and ``set param_ftp 0``, so
it fetches parameters with PARAM_REQUEST_LIST at once instead of timing out
on MAVLink FTP first. ``wp load`` a QGC WPL 110 file, ``wp list`` it back,
``param show PID_ALT_KP``.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.fleet_process import LOOPBACK, FleetProcess, Link, write_mission

pytestmark = pytest.mark.peer
_BESIDE = Path(sys.executable).parent / "mavproxy.py"
MAVPROXY = str(_BESIDE) if _BESIDE.exists() else (shutil.which("mavproxy.py") or str(_BESIDE))

# Line 0 is the home position by the format's convention; this vehicle flies every item,
# so home is given at the cruise altitude here (see README, "The fleet on the wire").
WAYPOINTS = """\
QGC WPL 110
0\t1\t3\t16\t0\t200\t0\t0\t55.8750000\t-4.2850000\t1228.65\t1
1\t0\t3\t16\t0\t200\t0\t0\t55.8800000\t-4.2800000\t1228.65\t1
2\t0\t3\t16\t0\t200\t0\t0\t55.8900000\t-4.2700000\t1228.65\t1
3\t0\t3\t16\t0\t200\t0\t0\t55.9000000\t-4.2600000\t1228.65\t1
"""
EXPECTED_DEG = [(55.875, -4.285), (55.88, -4.28), (55.89, -4.27), (55.9, -4.26)]


class MavProxy:
    def __init__(self, port: int, folder: Path) -> None:
        self.lines: list[str] = []
        self.proc = subprocess.Popen(
            [
                MAVPROXY,
                f"--master=udpout:{LOOPBACK}:{port}",
                "--mav20",
                "--source-system=250",
                "--default-modules=wp,param,cmdlong",
                "--cmd=set param_ftp 0",
                f"--state-basedir={folder}",
            ],
            cwd=folder,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def command(self, text: str) -> int:
        """Type a command; returns the output index to look from."""
        start = len(self.lines)
        assert self.proc.stdin is not None
        self.proc.stdin.write(text + "\n")
        self.proc.stdin.flush()
        return start

    def expect(self, pattern: str, after: int = 0, timeout_s: float = 10.0) -> list[str]:
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for i, line in enumerate(self.lines[after:], after):
                if regex.search(line):
                    return self.lines[after : i + 1]
            time.sleep(0.05)
        raise AssertionError(f"MAVProxy never printed {pattern!r}: {self.lines[after:]}")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5.0)
        self._reader.join(2.0)


@pytest.fixture
def fleet(tmp_path: Path) -> Iterator[FleetProcess]:
    with FleetProcess.start(write_mission(tmp_path), n=1, speedup=5) as f:
        yield f


@pytest.mark.skipif(not Path(MAVPROXY).exists(), reason="MAVProxy not installed")
def test_mavproxy_loads_lists_waypoints_and_shows_a_gain(
    fleet: FleetProcess, tmp_path: Path
) -> None:
    wp_file = tmp_path / "route.txt"
    wp_file.write_text(WAYPOINTS)
    mav = MavProxy(fleet.port(1), tmp_path)
    try:
        mav.expect(r"Detected vehicle 1:1", timeout_s=15.0)
        # Without FTP the parameter list arrives within a second or two.
        mav.expect(r"Received \d+ parameters", timeout_s=5.0)
        at = mav.command(f"wp load {wp_file}")
        mav.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", at)
        at = mav.command("wp list")
        listed = mav.expect(r"Saved \d+ waypoints to", at)
        rows = [line for line in listed if re.match(r"^(\S+> )?16 3 ", line)]
        listed_ll = [tuple(map(float, re.findall(r"(55\.\d+) (-4\.\d+)", r)[0])) for r in rows]
        assert np.allclose(listed_ll, EXPECTED_DEG, rtol=0, atol=2e-7), (
            listed_ll
        )  # MAVProxy truncates to degE7
        at = mav.command("param show PID_ALT_KP")
        shown = mav.expect(r"PID_ALT_KP\s+[\d.e-]+", at)[-1]
        assert float(shown.split()[-1]) > 0
    finally:
        mav.close()
    # The vehicle holds exactly the file's four items.
    with Link(fleet.port(1)) as link:
        link.wait("HEARTBEAT", resend=link.hello)
        items = link.download(1)
    assert [i.seq for i in items] == [0, 1, 2, 3]
    assert np.allclose([(i.x / 1e7, i.y / 1e7) for i in items], EXPECTED_DEG, rtol=0, atol=2e-7)
