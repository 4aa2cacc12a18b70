"""MAVProxy with `signing key PASS` and `set allow_unsigned 0` against a keyed `simfleet up`."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from tests.fleet_process import FleetProcess, write_mission
from tests.peer.test_mavproxy_fleet import EXPECTED_DEG, MAVPROXY, WAYPOINTS, MavProxy

pytestmark = pytest.mark.peer
PASSPHRASE = "correct-horse-battery-staple"  # MAVProxy takes one word


@pytest.mark.skipif(not Path(MAVPROXY).exists(), reason="MAVProxy not installed")
def test_mavproxy_with_the_passphrase_reads_parameters_and_uploads_a_mission_flown(
    tmp_path: Path,
) -> None:
    key_file = tmp_path / "fleet.key"
    key_file.write_text(PASSPHRASE + "\n")
    key_file.chmod(0o600)
    wp_file = tmp_path / "route.txt"
    wp_file.write_text(WAYPOINTS)
    extra = ["--signing-key-file", str(key_file)]
    with FleetProcess.start(write_mission(tmp_path), n=1, speedup=5, extra=extra) as fleet:
        mav = MavProxy(fleet.port(1), tmp_path)
        try:
            mav.command("module load signing")
            mav.command(f"signing key {PASSPHRASE}")
            mav.command("set allow_unsigned 0")
            mav.expect(r"Detected vehicle 1:1", timeout_s=15.0)
            at = mav.command("param fetch")
            mav.expect(r"Received \d+ parameters", at, timeout_s=15.0)
            at = mav.command(f"wp load {wp_file}")
            acked = at + len(mav.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", at))
            # The vehicle flies it: MAVProxy's wp module says each new current item
            # (MISSION_CURRENT), as the vehicle passes item 0 and goes on.
            mav.expect(r"^(\S+> )?waypoint [1-9]", acked, timeout_s=60.0)
            at = mav.command("wp list")
            listed = mav.expect(r"Saved \d+ waypoints to", at)
            rows = [line for line in listed if re.match(r"^(\S+> )?16 3 ", line)]
            got = [tuple(map(float, re.findall(r"(55\.\d+) (-4\.\d+)", r)[0])) for r in rows]
            assert np.allclose(got, EXPECTED_DEG, rtol=0, atol=2e-7), got
            at = mav.command("param show PID_ALT_KP")
            assert float(mav.expect(r"PID_ALT_KP\s+[\d.e-]+", at)[-1].split()[-1]) > 0
        finally:
            mav.close()
        fleet.stop()
        status = [line for line in fleet.stdout + fleet.stderr if "signed=" in line]
        assert all("bad-signature=0" in line for line in status)
