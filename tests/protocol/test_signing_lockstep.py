"""Keyed nodes over the lockstep network: signed commands obeyed, everything else only heard."""

from __future__ import annotations

import hashlib

from test_routing_lockstep import Inbox, events_of

from protocol.commands import CommandClient, CommandDone, CommandResult, CommandServer
from protocol.dialect_module import mavlink
from protocol.heartbeat import HeartbeatEmitter
from protocol.links.lockstep import LinkProfile, LockstepNetwork
from protocol.node import Node
from protocol.service import Microservice
from protocol.signing import SigningKey, SigningSession, Verdict

m = mavlink
VEHICLE, STATION = ("v", 1), ("gcs", 1)
KEY = SigningKey(hashlib.sha256(b"puma fleet").digest())
WRONG_KEY = SigningKey(hashlib.sha256(b"guess").digest())
UNIX_T0_S = 1.7e9


def make_node(
    system: int, services: list[Microservice], key: SigningKey | None, net: LockstepNetwork
) -> Node:
    if key is None:
        return Node(system, 1 if system != 255 else 190, services)
    session = SigningSession(key)
    return Node(
        system, 1 if system != 255 else 190, services, signing=session,
        wall_clock=lambda: UNIX_T0_S + net.now_s,
    )  # fmt: skip


def command_round(
    vehicle_key: SigningKey | None, station_key: SigningKey | None
) -> tuple[Node, Node, list[CommandDone], Inbox]:
    """A vehicle and a station heartbeating at each other; the station sends one command."""
    net = LockstepNetwork(3, default_profile=LinkProfile(latency_s=0.01))
    vehicle = make_node(1, [HeartbeatEmitter(), CommandServer()], vehicle_key, net)
    commands = CommandClient(timeout_s=0.5, retries=3)
    inbox = Inbox()
    station_services = [HeartbeatEmitter(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID), commands, inbox]
    station = make_node(255, station_services, station_key, net)
    net.attach(vehicle, VEHICLE, outputs=[STATION])  # as simfleet up --out
    net.attach(station, STATION, outputs=[VEHICLE])
    net.run_for(1.1)
    token = commands.send_long(1, 1, m.MAV_CMD_REQUEST_MESSAGE, [148], now_s=net.now_s)
    net.flush()
    done: list[CommandDone] = []
    assert net.run_until(lambda: bool(events_of(station, CommandDone, done)), 10.0)
    assert done[0].token == token
    return vehicle, station, done, inbox


def test_keyed_nodes_sign_everything_and_obey_each_other() -> None:
    vehicle, station, done, inbox = command_round(KEY, KEY)
    assert done[0].accepted and done[0].attempts == 1
    assert any(msg.get_type() == "AUTOPILOT_VERSION" for msg in inbox.got)
    for node in (vehicle, station):
        c = node.counters
        assert c.signed == c.received > 0
        assert (c.unsigned_heard, c.unsigned_refused, c.bad_signature, c.replayed) == (0, 0, 0, 0)
        assert node.refused_systems == {}
    assert all(msg.get_signed() is False for msg in inbox.got)  # unkeyed decoder: not judged
    assert all(msg._header.incompat_flags == 1 for msg in inbox.got)


def test_a_keyed_vehicle_answers_no_unsigned_command_but_keeps_sending_telemetry() -> None:
    vehicle, _station, done, inbox = command_round(KEY, None)
    assert done[0].result is CommandResult.TIMEOUT and done[0].attempts == 4
    c = vehicle.counters
    assert c.signed == 0 and c.unsigned_refused == 4 and c.unsigned_heard > 0
    assert vehicle.refused_systems == {255: Verdict.UNSIGNED}
    # Heard by its heartbeat: sent the (signed) heartbeats, which an unkeyed node reads.
    assert [msg.get_type() for msg in inbox.got].count("HEARTBEAT") >= 2
    assert not [msg for msg in inbox.got if msg.get_type() == "AUTOPILOT_VERSION"]


def test_a_vehicle_keyed_otherwise_is_not_obeyed_and_the_station_hears_nothing_from_it() -> None:
    vehicle, station, done, inbox = command_round(KEY, WRONG_KEY)
    assert done[0].result is CommandResult.TIMEOUT
    assert vehicle.counters.bad_signature > 4 and vehicle.counters.signed == 0
    assert station.counters.bad_signature > 0 and station.counters.received == 0
    assert vehicle.refused_systems == {255: Verdict.BAD_SIGNATURE}
    assert station.refused_systems == {1: Verdict.BAD_SIGNATURE}
    assert inbox.got == []


def test_an_unkeyed_vehicle_is_only_heard_by_a_keyed_station() -> None:
    _vehicle, station, done, inbox = command_round(None, KEY)
    # The vehicle obeys (it has no key) but the station takes nothing it says.
    assert done[0].result is CommandResult.TIMEOUT
    assert inbox.got == [] and station.counters.unsigned_heard > 0
    assert station.counters.unsigned_refused >= 1  # the COMMAND_ACKs and AUTOPILOT_VERSIONs
    assert station.refused_systems == {1: Verdict.UNSIGNED}
    assert station.addresses_of(1) == [VEHICLE]  # a peer: telemetry would go to it


def test_a_replayed_or_mavlink1_command_is_dropped_and_counted() -> None:
    vehicle = Node(1, 1, [CommandServer()], signing=SigningSession(KEY))
    sender = Node(255, 190, signing=SigningSession(KEY), wall_clock=lambda: UNIX_T0_S)
    client = CommandClient()
    sender.add_service(client)
    client.send_long(1, 1, m.MAV_CMD_REQUEST_MESSAGE, [148], now_s=0.0)
    ((frame, _),) = sender.datagrams_to_send(0.0)
    vehicle.receive_datagram(frame, STATION, 0.0)
    assert len(vehicle.datagrams_to_send(0.0)) == 2  # COMMAND_ACK and AUTOPILOT_VERSION
    vehicle.receive_datagram(frame, STATION, 0.1)
    v1 = m.MAVLink(None, 255, 190)
    cmd = m.MAVLink_command_long_message(1, 1, m.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    vehicle.receive_datagram(cmd.pack(v1, force_mavlink1=True), STATION, 0.2)
    heartbeat = m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(v1, force_mavlink1=True)
    vehicle.receive_datagram(heartbeat, STATION, 0.3)
    assert vehicle.datagrams_to_send(0.3) == []
    c = vehicle.counters
    assert (c.signed, c.replayed, c.unsigned_refused, c.unsigned_heard) == (1, 1, 2, 0)
    assert vehicle.refused_systems == {255: Verdict.REPLAYED}


def test_an_unkeyed_node_pays_nothing_for_signing() -> None:
    node = Node(1, 1)
    assert node.signing is None and node.codec.signing is None
    frame = node.codec.encode(m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    assert frame[2] == 0 and len(frame) == 12 + 9
