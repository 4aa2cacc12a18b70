"""Routing by (system, component) end to end: two stations on system 255, a companion computer.

Over the lockstep network with latency, a second station on system 255 that keeps
talking must not capture the mission requests and the final ACK meant for the
station that uploads, and a companion computer (1, 191) on its own port must not
capture the commands meant for the autopilot (1, 1).
"""

from __future__ import annotations

from typing import Any

from test_mission_harness import make_items

from protocol.commands import CommandClient, CommandDone, CommandServer
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.heartbeat import HeartbeatEmitter
from protocol.links.lockstep import LinkProfile, LockstepNetwork
from protocol.mission_client import MissionClient, TransferDone
from protocol.mission_server import MissionServer
from protocol.node import Node
from protocol.service import Microservice

m = mavlink
VEHICLE, STATION, OTHER_STATION, COMPANION = ("v", 1), ("gcs", 1), ("gcs", 2), ("companion", 1)


class Chatter(Microservice):
    """Sends a heartbeat every ``period_s``: a station or companion that keeps talking."""

    def __init__(self, mav_type: int, period_s: float) -> None:
        super().__init__()
        self.mav_type, self.period_s, self.next_s = mav_type, period_s, 0.0

    def get_timer(self) -> float | None:
        return self.next_s

    def handle_timer(self, now_s: float) -> None:
        self._send(m.MAVLink_heartbeat_message(self.mav_type, 8, 0, 0, 4, 3))
        self.next_s = now_s + self.period_s


class Inbox(Microservice):
    def __init__(self) -> None:
        super().__init__()
        self.got: list[MAVLinkMessage] = []

    def handle_message(self, msg: MAVLinkMessage, now_s: float) -> None:
        self.got.append(msg)


def events_of(node: Node, kind: type, into: list[Any]) -> list[Any]:
    into.extend(e for e in node.take_events() if isinstance(e, kind))
    return into


def test_a_second_station_on_system_255_does_not_capture_an_upload() -> None:
    net = LockstepNetwork(1, default_profile=LinkProfile(latency_s=0.02))
    vehicle = Node(1, 1, [HeartbeatEmitter(), MissionServer(1, 1, current_interval_s=None)])
    client = MissionClient(1, 1, own_system_id=255, own_component_id=190)
    station = Node(255, 190, [client])
    other = Node(255, 191, [Chatter(m.MAV_TYPE_GCS, 0.005), inbox := Inbox()])
    net.attach(vehicle, VEHICLE)
    net.attach(station, STATION, outputs=[VEHICLE])
    net.attach(other, OTHER_STATION, outputs=[VEHICLE])
    # Items get lost on the way, so the vehicle re-requests them on its own timer: then
    # the station it re-requests from is whoever its routing picks, not who spoke last.
    net.set_profile(STATION, VEHICLE, LinkProfile(latency_s=0.02, loss=0.3), both_ways=False)
    net.run_for(0.1)  # the vehicle has heard both
    items = make_items(20)
    token = client.upload(items, net.now_s)
    done: list[TransferDone] = []
    assert net.run_until(lambda: bool(events_of(station, TransferDone, done)), 60.0)
    assert done[0].token == token and done[0].ok
    meant_for_the_uploader = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
    assert not [msg for msg in inbox.got if msg.get_type() in meant_for_the_uploader]


def test_a_companion_computer_on_another_port_does_not_capture_the_autopilots_commands() -> None:
    net = LockstepNetwork(2, default_profile=LinkProfile(latency_s=0.02))
    autopilot = Node(1, 1, [HeartbeatEmitter(), CommandServer()])
    companion = Node(1, 191, [Chatter(m.MAV_TYPE_ONBOARD_CONTROLLER, 0.005), inbox := Inbox()])
    commands = CommandClient(timeout_s=0.5, retries=3)
    station = Node(255, 190, [commands])
    net.attach(autopilot, VEHICLE, outputs=[STATION])
    net.attach(companion, COMPANION, outputs=[STATION])
    net.attach(station, STATION)
    net.run_for(1.1)  # the station has heard both
    tokens = [commands.send_long(1, 1, m.MAV_CMD_REQUEST_MESSAGE, [148], now_s=net.now_s)]
    net.flush()
    done: list[CommandDone] = []
    assert net.run_until(lambda: bool(events_of(station, CommandDone, done)), 10.0)
    assert [d.token for d in done] == tokens and done[0].accepted and done[0].attempts == 1
    assert not [msg for msg in inbox.got if msg.get_type() == "COMMAND_LONG"]
