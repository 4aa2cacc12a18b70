"""SETUP_SIGNING: a key changes only by a message signed with the current key, or by TOFU."""

from __future__ import annotations

import hashlib

from protocol.commands import CommandServer
from protocol.dialect_module import mavlink
from protocol.node import Node
from protocol.signing import SigningKey, SigningSession, Verdict
from protocol.signing_setup import SigningSetUp, SigningSetupServer

m = mavlink
OLD = SigningKey(hashlib.sha256(b"old").digest())
NEW = SigningKey(hashlib.sha256(b"new").digest())
UNIX_S = 1.7e9
STATION = ("gcs", 14550)


def vehicle(
    key: SigningKey | None, accept_unkeyed: bool = False
) -> tuple[Node, SigningSetupServer]:
    node = Node(1, 1, [CommandServer()], signing=None if key is None else SigningSession(key),
                wall_clock=lambda: UNIX_S)  # fmt: skip
    setup = SigningSetupServer(node, lambda: UNIX_S, accept_unkeyed=accept_unkeyed)
    node.add_service(setup)
    return node, setup


def station(key: SigningKey | None) -> Node:
    signing = None if key is None else SigningSession(key)
    return Node(255, 190, signing=signing, wall_clock=lambda: UNIX_S + 1)


def send(sender: Node, target: Node, msg: m.MAVLink_message) -> list[bytes]:
    """``msg`` from ``sender`` to ``target``; what ``target`` answers."""
    frame = sender.codec.encode(msg, UNIX_S + 1)
    target.receive_datagram(frame, STATION, 0.0)
    return [data for data, _ in target.datagrams_to_send(0.0)]


def setup_signing(key: bytes, stamp: int = 1) -> m.MAVLink_message:
    return m.MAVLink_setup_signing_message(1, 1, list(key), stamp)


def command() -> m.MAVLink_message:
    return m.MAVLink_command_long_message(1, 1, m.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)


def test_an_unsigned_setup_is_refused_by_a_keyed_vehicle() -> None:
    node, setup = vehicle(OLD)
    send(station(None), node, setup_signing(NEW.secret))
    assert node.refused_systems == {255: Verdict.UNSIGNED}
    assert setup.take_events() == []
    assert send(station(OLD), node, command())  # still the old key
    assert not send(station(NEW), node, command())


def test_a_setup_signed_with_the_current_key_rotates_it_and_the_old_key_is_refused() -> None:
    node, setup = vehicle(OLD)
    old_station = station(OLD)
    assert send(old_station, node, setup_signing(NEW.secret, stamp=10**12)) == []
    (event,) = setup.take_events()
    assert event == SigningSetUp(255, True, 0.0)
    assert node.signing is not None and node.signing.last_stamp >= 10**12
    assert not send(old_station, node, command())
    assert node.counters.bad_signature == 1
    answers = send(station(NEW), node, command())
    assert answers and all(frame[2] & 1 for frame in answers)
    assert int.from_bytes(answers[0][-12:-6], "little") > 10**12  # stamps continue above


def test_an_all_zero_key_and_stamp_signed_with_the_key_switch_signing_off() -> None:
    node, setup = vehicle(OLD)
    send(station(OLD), node, setup_signing(bytes(32), stamp=0))
    assert node.signing is None and node.codec.signing is None
    assert setup.take_events()[0].enabled is False
    answers = send(station(None), node, command())
    assert answers and not answers[0][2] & 1


def test_an_unkeyed_vehicle_refuses_a_setup_unless_told_to_trust_the_first() -> None:
    node, setup = vehicle(None)
    send(station(None), node, setup_signing(NEW.secret))
    assert node.signing is None and setup.refused == 1
    node, setup = vehicle(None, accept_unkeyed=True)
    send(station(None), node, setup_signing(NEW.secret))
    assert node.signing is not None
    assert not send(station(None), node, command())
    assert send(station(NEW), node, command())
