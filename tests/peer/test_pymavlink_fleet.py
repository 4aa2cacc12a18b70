"""Plain pymavlink (``mavutil.mavlink_connection``) against `simfleet up` as a process."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.fleet_process import LOOPBACK, FleetProcess, write_mission

pytestmark = pytest.mark.peer


@pytest.fixture
def fleet(tmp_path: Path) -> Iterator[FleetProcess]:
    with FleetProcess.start(write_mission(tmp_path), n=2, speedup=5) as f:
        yield f


def test_pymavlink_sees_a_helicopter_with_mission_int_and_mavlink2(
    fleet: FleetProcess, monkeypatch: pytest.MonkeyPatch
) -> None:
    # pymavlink speaks MAVLink 1 unless told otherwise (DESIGN.md pitfall).
    monkeypatch.setitem(os.environ, "MAVLINK20", "1")
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(
        f"udpout:{LOOPBACK}:{fleet.port(2)}", source_system=255, dialect="common"
    )
    try:
        mav = conn.mav
        conn.mav.heartbeat_send(
            mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
        )
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=5.0)
        assert hb is not None
        assert hb.get_srcSystem() == 2
        assert hb.type == mavutil.mavlink.MAV_TYPE_HELICOPTER
        assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_GENERIC
        assert hb.get_msgbuf()[0] == 0xFD  # a MAVLink 2 frame
        version = None
        for _ in range(5):
            mav.command_long_send(
                2, 1, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                mavutil.mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0,
            )  # fmt: skip
            version = conn.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=1.0)
            if version is not None:
                break
        assert version is not None
        assert version.get_srcSystem() == 2
        assert version.capabilities & mavutil.mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert version.capabilities & mavutil.mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        position = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5.0)
        assert position is not None
        assert position.relative_alt / 1000 == pytest.approx(1228.65, abs=20.0)
    finally:
        conn.close()
