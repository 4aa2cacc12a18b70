"""``flight.tlog`` read back by pymavlink and its ``mavlogdump.py``.

A short lockstep flight of the paper mission logs every datagram the station
sends and receives; the log must hold exactly what the station's own frame
counters say, in the order it was seen, stamped in mission time from the
fixed lockstep epoch, and a log cut mid-packet must read up to the cut.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path

import pytest
from pymavlink import mavutil

from gcs.launcher import fly_lockstep, run_lockstep
from gcs.station import GCS_SYSTEM_ID, GroundStation
from gcs.tlog import LOCKSTEP_EPOCH_S, TLOG_NAME, TlogWriter, lockstep_stamp, read_tlog
from protocol.codec import Codec
from protocol.dialect_module import mavlink as mav
from protocol.mission_file import load_mission
from tests.fleet_process import ROOT

MISSION_S = 60.0


@dataclass
class Logged:
    station: GroundStation
    path: Path


@pytest.fixture(scope="module")
def logged(tmp_path_factory: pytest.TempPathFactory) -> Logged:
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    mission = replace(mission, search=replace(mission.search, time_limit_s=MISSION_S))
    writer = TlogWriter(io.BytesIO(), lockstep_stamp)
    flight = fly_lockstep(mission, packet_log=writer)
    path = tmp_path_factory.mktemp("tlog") / TLOG_NAME
    path.write_bytes(writer.getvalue())
    return Logged(flight.station, path)


def pymavlink_messages(path: Path) -> list[object]:
    os.environ["MAVLINK20"] = "1"
    conn = mavutil.mavlink_connection(str(path))
    out = []
    while (msg := conn.recv_match()) is not None:
        out.append(msg)
    conn.close()
    return out


def test_tlog_packet_counts_per_system_and_direction_equal_the_station_counters(
    logged: Logged,
) -> None:
    messages = pymavlink_messages(logged.path)
    assert not [m for m in messages if m.get_type() == "BAD_DATA"]  # type: ignore[attr-defined]
    # The sender's system id from the frame itself (byte 5 of a MAVLink 2 header):
    # pymavlink leaves it 0 on the dialect's own messages, which it does not know.
    by_system = Counter(m.get_msgbuf()[5] for m in messages)  # type: ignore[attr-defined]
    counters = logged.station.counters
    assert by_system.pop(GCS_SYSTEM_ID) == counters.sent
    # Every frame heard is logged: those handed to the services, those for another
    # system, and those of a type no service handles (checked, not decoded).
    heard = counters.received + counters.dropped_by_target + counters.ignored
    assert sum(by_system.values()) == heard
    # Per vehicle: what the project's own codec reads from the same log.
    codec = Codec(GCS_SYSTEM_ID, 190)
    records, torn = read_tlog(logged.path.read_bytes())
    assert not torn
    ours = Counter(
        msg.get_srcSystem() for _, packet in records for msg in codec.decode_datagram(packet)
    )
    del ours[GCS_SYSTEM_ID]
    assert by_system == ours
    assert sorted(by_system) == [1, 2, 3, 4]


def test_tlog_stamps_are_mission_time_from_the_lockstep_epoch_in_order(logged: Logged) -> None:
    stamps = [m._timestamp for m in pymavlink_messages(logged.path)]  # type: ignore[attr-defined]
    assert stamps == sorted(stamps)
    assert stamps[0] >= LOCKSTEP_EPOCH_S
    assert stamps[-1] - LOCKSTEP_EPOCH_S == pytest.approx(MISSION_S, abs=2.0)


def test_mavlogdump_reads_the_whole_tlog(logged: Logged) -> None:
    dump = subprocess.run(
        [sys.executable, str(Path(sys.executable).with_name("mavlogdump.py")), str(logged.path)],
        capture_output=True,
        text=True,
        env={**os.environ, "MAVLINK20": "1"},
        timeout=120,
    )
    assert dump.returncode == 0, dump.stderr
    lines = dump.stdout.splitlines()
    assert len(lines) == len(read_tlog(logged.path.read_bytes())[0])
    assert not any("BAD_DATA" in line for line in lines)


def test_a_tlog_cut_mid_packet_reads_up_to_the_cut(logged: Logged, tmp_path: Path) -> None:
    data = logged.path.read_bytes()
    records, _ = read_tlog(data)
    whole = sum(8 + len(p) for _, p in records[:100])
    cut = tmp_path / TLOG_NAME
    cut.write_bytes(data[: whole + 8 + len(records[100][1]) // 2])
    assert len(pymavlink_messages(cut)) == 100
    kept, torn = read_tlog(cut.read_bytes())
    assert torn and kept == records[:100]


def test_gcs_run_lockstep_leaves_flight_tlog_in_the_run_folder(tmp_path: Path) -> None:
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    mission = replace(mission, search=replace(mission.search, time_limit_s=20.0))
    run_lockstep(mission, tmp_path, events=False, plot=False)
    records, torn = read_tlog((tmp_path / TLOG_NAME).read_bytes())
    assert records and not torn


def test_a_setup_signing_is_logged_with_its_key_blanked_and_a_valid_crc() -> None:
    key = bytes(range(1, 33))
    frame = Codec(255, 190).encode(mav.MAVLink_setup_signing_message(1, 1, list(key), 77))
    heartbeat = Codec(1, 1).encode(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    tlog = TlogWriter(io.BytesIO(), lockstep_stamp)
    tlog.received(heartbeat + frame, 1.0)
    tlog.sent(frame, 2.0)
    data = tlog.getvalue()
    assert key not in data and key[:8] not in data
    records, torn = read_tlog(data)
    assert not torn and len(records) == 3
    decoded = [Codec(9, 9).decode_datagram(packet) for _, packet in records]
    assert [len(msgs) for msgs in decoded] == [1, 1, 1]  # every CRC right
    blanked = decoded[1][0]
    assert list(blanked.secret_key) == [0] * 32 and blanked.initial_timestamp == 77
