"""What vehicles tell the operator (STATUSTEXT) reaches the station's log, status line and view."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from gcs.fleet_view import StatusText
from gcs.run_log import event_record
from gcs.station import WARNING_SHOWN_S, GroundStation
from gcs.web.live import LiveView
from protocol.codec import Codec
from protocol.dialect_module import mavlink
from protocol.mission_file import load_plan
from tests.fleet_process import write_mission

m = mavlink
VEHICLE = ("vehicle", 14601)
LOST = "GCS link lost: failsafe, orbiting here"


class Vehicle:
    """Vehicle 1 as datagrams handed to the station by hand."""

    def __init__(self, station: GroundStation) -> None:
        self.station = station
        self.codec = Codec(1, 1)

    def send(self, msg: Any, now_s: float) -> None:
        self.station.receive_datagram(self.codec.encode(msg), VEHICLE, now_s)

    def text(self, severity: int, text: str, now_s: float) -> None:
        self.send(m.MAVLink_statustext_message(severity, text.encode(), 0, 0), now_s)


def started(tmp_path: Path, records: list[dict[str, Any]]) -> tuple[GroundStation, Vehicle]:
    station = GroundStation(
        load_plan(write_mission(tmp_path)),
        on_event=lambda t_s, event: records.append(event_record(t_s, event)),
        process_period_s=1.0,
    )
    vehicle = Vehicle(station)
    vehicle.send(
        m.MAVLink_heartbeat_message(m.MAV_TYPE_HELICOPTER, m.MAV_AUTOPILOT_GENERIC, 0, 0, 4, 3),
        0.0,
    )
    vehicle.send(m.MAVLink_system_time_message(0, 61_000), 0.1)
    return station, vehicle


def test_every_statustext_is_logged_with_vehicle_severity_text_and_mission_time(
    tmp_path: Path,
) -> None:
    records: list[dict[str, Any]] = []
    station, vehicle = started(tmp_path, records)
    vehicle.text(m.MAV_SEVERITY_CRITICAL, LOST, 0.2)
    vehicle.text(m.MAV_SEVERITY_INFO, "x" * 50, 0.3)  # the longest: no NUL to end it
    station.handle_timer(1.0)
    assert [r for r in records if r["kind"] == "StatusText"] == [
        {"t_s": 61.0, "kind": "StatusText", "system_id": 1, "time_s": 61.0, "severity": 2,
         "severity_name": "CRITICAL", "text": LOST},
        {"t_s": 61.0, "kind": "StatusText", "system_id": 1, "time_s": 61.0, "severity": 6,
         "severity_name": "INFO", "text": "x" * 50},
    ]  # fmt: skip


def test_the_newest_warning_stays_in_the_status_line_for_a_while_and_in_one_line_at_least(
    tmp_path: Path,
) -> None:
    station, vehicle = started(tmp_path, [])
    vehicle.text(m.MAV_SEVERITY_CRITICAL, LOST, 0.2)
    vehicle.text(m.MAV_SEVERITY_NOTICE, "GCS link regained: resuming mission", 0.3)
    station.handle_timer(1.0)
    shown = f"; vehicle 1 CRITICAL: {LOST}"
    assert station.status_line().endswith(shown)  # a notice does not push a warning out
    station.handle_timer(1.0 + WARNING_SHOWN_S - 0.5)
    assert station.status_line().endswith(shown)
    station.handle_timer(1.0 + WARNING_SHOWN_S)
    assert "vehicle 1" not in station.status_line()
    # A warning that came and went between two lines is still shown once.
    vehicle.text(m.MAV_SEVERITY_WARNING, "Avoiding obstacle: turning port", 20.0)
    station.handle_timer(21.0)
    station.handle_timer(40.0)
    assert station.status_line().endswith("; vehicle 1 WARNING: Avoiding obstacle: turning port")
    assert "vehicle 1" not in station.status_line()


def test_the_live_view_lists_statustext_in_its_feed(tmp_path: Path) -> None:
    station, _ = started(tmp_path, [])
    live = LiveView(station)
    live.on_event(61.0, StatusText(1, 61.0, m.MAV_SEVERITY_CRITICAL, "CRITICAL", LOST))
    (record,) = json.loads(live.feed())
    assert (record["kind"], record["system_id"], record["severity"], record["text"]) == (
        "StatusText", 1, 2, LOST,
    )  # fmt: skip
