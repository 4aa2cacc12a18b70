"""The station takes a vehicle's upload acknowledgement and its reached items in arrival order.

A scripted vehicle (system 1, our own codec) feeds the station datagram by
datagram, so that an upload's MISSION_ACK and a MISSION_ITEM_REACHED land
in one processing period, in either order: a reached item number names an
item of the plan the vehicle held when it sent it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gcs.station import GroundStation
from protocol.codec import Codec
from protocol.dialect_module import mavlink
from protocol.mission_file import load_plan
from tests.fleet_process import write_mission

m = mavlink
VEHICLE = ("vehicle", 14601)


class ScriptedVehicle:
    """Vehicle 1 as datagrams handed to the station by hand, at given node-clock times."""

    def __init__(self, station: GroundStation) -> None:
        self.station = station
        self.codec = Codec(1, 1)
        self.reader = Codec(1, 1)

    def send(self, msg: Any, now_s: float) -> None:
        self.station.receive_datagram(self.codec.encode(msg), VEHICLE, now_s)

    def heartbeat(self, now_s: float) -> None:
        self.send(
            m.MAVLink_heartbeat_message(m.MAV_TYPE_HELICOPTER, m.MAV_AUTOPILOT_GENERIC, 0, 0, 4, 3),
            now_s,
        )

    def upload_count(self, now_s: float) -> int | None:
        """The item count of a MISSION_COUNT the station just sent us, if any."""
        counts = [
            msg.count
            for data, _ in self.station.datagrams_to_send(now_s)
            for msg in self.reader.decode_datagram(data)
            if msg.get_type() == "MISSION_COUNT"
        ]
        return counts[-1] if counts else None

    def request_items(self, count: int, now_s: float) -> None:
        for seq in range(count):
            self.send(m.MAVLink_mission_request_int_message(255, 190, seq, 0), now_s)

    def ack(self, now_s: float) -> None:
        self.send(m.MAVLink_mission_ack_message(255, 190, m.MAV_MISSION_ACCEPTED, 0), now_s)

    def reached(self, seq: int, now_s: float) -> None:
        self.send(m.MAVLink_mission_item_reached_message(seq), now_s)


def start(tmp_path: Path) -> tuple[GroundStation, ScriptedVehicle, int]:
    """A station (1 s period) that has just sent vehicle 1 its first plan (count returned)."""
    station = GroundStation(load_plan(write_mission(tmp_path)), process_period_s=1.0)
    vehicle = ScriptedVehicle(station)
    vehicle.heartbeat(0.0)
    station.handle_timer(0.0)
    count = vehicle.upload_count(0.0)
    assert count is not None
    return station, vehicle, count


def test_an_item_reached_after_the_upload_ack_in_one_period_names_the_new_plans_item(
    tmp_path: Path,
) -> None:
    # The station handled the vehicle's reports before the mission client's TransferDone:
    # item 0 of the new plan was looked up in the old, empty one and the point never passed.
    station, vehicle, count = start(tmp_path)
    first_plan = station.dispatcher.newest(1)
    vehicle.request_items(count, 0.2)
    vehicle.ack(0.3)
    vehicle.reached(0, 0.6)
    vehicle.heartbeat(0.9)
    station.handle_timer(1.0)
    assert station.dispatcher.held(1) == first_plan[1:]


def test_an_item_reached_before_the_upload_ack_in_one_period_names_the_old_plans_item(
    tmp_path: Path,
) -> None:
    station, vehicle, count = start(tmp_path)
    vehicle.request_items(count, 0.2)
    vehicle.ack(0.3)
    vehicle.heartbeat(0.9)
    station.handle_timer(1.0)
    old_plan = station.dispatcher.held(1)
    assert len(old_plan) == 2
    # The vehicle reaches item 0 of the plan it holds; the station tops the plan up
    # (old item 1 first) and uploads it; before its ACK the vehicle reports item 1 of
    # the old plan, and both land in the next period.
    vehicle.reached(0, 1.2)
    vehicle.heartbeat(1.9)
    station.handle_timer(2.0)
    count = vehicle.upload_count(2.0)
    assert count is not None
    new_plan = station.dispatcher.newest(1)
    assert new_plan[0] is old_plan[1]
    vehicle.request_items(count, 2.2)
    vehicle.reached(1, 2.3)
    vehicle.ack(2.4)
    vehicle.heartbeat(2.9)
    station.handle_timer(3.0)
    # Old item 1 is behind the vehicle; the new plan's second point is still ahead.
    held = station.dispatcher.held(1)
    assert all(w is not old_plan[1] for w in held)
    assert held[0] is new_plan[1]
