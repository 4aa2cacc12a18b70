"""Node: target filtering, peer routing, service dispatch, timers, counters."""

from __future__ import annotations

import logging
from typing import Any

import pytest

from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.node import MAX_PEERS, MAX_SOURCE_ADDRESSES, MAX_SOURCES, MAX_TAILS, Node
from protocol.service import Microservice
from protocol.signing import SigningSession, key_from_text

GCS = ("127.0.0.1", 14550)
OTHER_GCS = ("127.0.0.1", 14540)
AUTOPILOT = ("127.0.0.1", 14601)
COMPANION = ("127.0.0.1", 14701)


class Recorder(Microservice):
    """Records what it is fed; sends and wakes on request."""

    def __init__(self, timer: float | None = None) -> None:
        super().__init__()
        self.seen: list[MAVLinkMessage] = []
        self.timer = timer
        self.woken: list[float] = []

    def handle_message(self, msg: MAVLinkMessage, now_s: float) -> None:
        self.seen.append(msg)
        self._emit(("seen", msg.get_type()))

    def get_timer(self) -> float | None:
        return self.timer

    def handle_timer(self, now_s: float) -> None:
        self.woken.append(now_s)
        self.timer = None

    def send(self, msg: Any) -> None:
        self._send(msg)


def command(target_system: int, target_component: int) -> MAVLinkMessage:
    return mavlink.MAVLink_command_long_message(
        target_system, target_component, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0
    )


def heartbeat() -> MAVLinkMessage:
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, 8, 0, 0, 0, 3)


class Heartbeats(Microservice):
    """Handles HEARTBEAT only, through the named-handler dispatch."""

    def __init__(self, log: list[str], name: str) -> None:
        super().__init__()
        self.log, self.name = log, name

    def handle_heartbeat(self, msg: MAVLinkMessage, now_s: float) -> None:
        self.log.append(self.name)


def test_each_type_goes_to_the_services_handling_it_in_order_also_those_added_later() -> None:
    log: list[str] = []
    everything = Recorder()
    node = Node(1, 1, [Heartbeats(log, "a"), everything])
    gcs = Codec(255, 190)
    node.receive_datagram(gcs.encode(heartbeat()), GCS, 0.0)
    node.receive_datagram(gcs.encode(command(1, 1)), GCS, 0.1)
    node.add_service(Heartbeats(log, "b"))
    node.receive_datagram(gcs.encode(heartbeat()), GCS, 0.2)
    assert log == ["a", "a", "b"]
    assert [m.get_type() for m in everything.seen] == ["HEARTBEAT", "COMMAND_LONG", "HEARTBEAT"]


def test_messages_are_dispatched_to_every_service_in_order() -> None:
    a, b = Recorder(), Recorder()
    node = Node(1, 1, [a, b])
    node.receive_datagram(Codec(255, 190).encode(heartbeat()), GCS, 0.0)
    assert [m.get_type() for m in a.seen] == ["HEARTBEAT"] == [m.get_type() for m in b.seen]
    assert node.take_events() == [("seen", "HEARTBEAT"), ("seen", "HEARTBEAT")]
    assert node.counters.received == 1


def test_message_for_another_system_is_dropped_and_counted() -> None:
    rec = Recorder()
    node = Node(1, 1, [rec])
    node.receive_datagram(Codec(255, 190).encode(command(7, 1)), GCS, 0.0)
    assert rec.seen == []
    assert node.counters.dropped_by_target == 1 and node.counters.received == 0


def test_target_component_zero_and_one_both_mean_the_autopilot() -> None:
    rec = Recorder()
    node = Node(1, 1, [rec])
    gcs = Codec(255, 190)
    for tsys, tcomp in [(1, 0), (1, 1), (0, 0), (1, 100)]:
        node.receive_datagram(gcs.encode(command(tsys, tcomp)), GCS, 0.0)
    assert len(rec.seen) == 3  # component 100 (a camera) is not us
    assert node.counters.dropped_by_target == 1


def test_accept_any_target_switches_the_filter_off() -> None:
    rec = Recorder()
    node = Node(1, 1, [rec], accept_any_target=True)
    node.receive_datagram(Codec(255, 190).encode(command(7, 1)), GCS, 0.0)
    assert len(rec.seen) == 1


def test_gcs_node_accepts_what_targets_its_own_component() -> None:
    rec = Recorder()
    gcs = Node(255, 190, [rec])
    ack = mavlink.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190)
    other = mavlink.MAVLink_command_ack_message(400, 0, 0, 0, 245, 190)
    vehicle = Codec(1, 1)
    gcs.receive_datagram(vehicle.encode(ack), ("127.0.0.1", 14601), 0.0)
    gcs.receive_datagram(vehicle.encode(other), ("127.0.0.1", 14601), 0.0)
    assert len(rec.seen) == 1 and gcs.counters.dropped_by_target == 1


def test_reply_goes_unicast_to_where_the_target_system_was_heard() -> None:
    rec = Recorder()
    node = Node(1, 1, [rec])
    node.receive_datagram(Codec(255, 190).encode(heartbeat()), GCS, 0.0)
    node.receive_datagram(Codec(245, 190).encode(heartbeat()), OTHER_GCS, 0.0)
    rec.send(mavlink.MAVLink_command_ack_message(400, 0, 0, 0, 245, 190))
    rec.send(mavlink.MAVLink_command_ack_message(400, 0, 0, 0, 200, 190))  # never heard of
    rec.send(mavlink.MAVLink_heartbeat_message(13, 0, 0, 0, 3, 3))  # no target
    (ack, dest1), (_, dest2), (_, dest3) = node.datagrams_to_send(0.5)
    assert dest1 == OTHER_GCS and dest2 is None and dest3 is None
    assert sorted(node.broadcast_addresses([GCS, ("127.0.0.1", 1)], 0.5)) == sorted(
        [GCS, OTHER_GCS, ("127.0.0.1", 1)]
    )
    (back,) = Codec(245, 190).decode_datagram(ack)
    assert back.get_srcSystem() == 1 and back.get_srcComponent() == 1  # node's own ids
    assert node.counters.sent == 3


def test_peers_are_forgotten_after_the_peer_timeout() -> None:
    rec = Recorder()
    node = Node(1, 1, [rec], peer_timeout_s=5.0)
    node.receive_datagram(Codec(255, 190).encode(heartbeat()), GCS, 0.0)
    assert node.recent_peers(4.9) == [GCS]
    assert node.addresses_of(255) == [GCS]
    assert node.recent_peers(5.1) == []
    node.now_s = 5.1
    assert node.addresses_of(255) == []


def test_timer_is_the_earliest_over_services_and_only_due_services_wake() -> None:
    early, late, idle = Recorder(2.0), Recorder(5.0), Recorder(None)
    node = Node(1, 1, [late, idle, early])
    assert node.get_timer() == 2.0
    node.handle_timer(2.0)
    assert early.woken == [2.0] and late.woken == [] and idle.woken == []
    assert node.get_timer() == 5.0
    node.add_service(Recorder(1.0))
    assert node.get_timer() == 1.0


def test_garbage_is_counted_bad_and_nothing_is_dispatched() -> None:
    rec = Recorder()
    node = Node(1, 1, [rec])
    node.receive_datagram(b"\xfd\x09garbage-and-more", GCS, 0.0)
    assert rec.seen == [] and node.counters.bad >= 1
    assert node.peers == {}  # nothing valid: no peer recorded


def distance_sensor(max_cm: int) -> MAVLinkMessage:
    return mavlink.MAVLink_distance_sensor_message(0, 1, max_cm, 100, 0, 0, 0, 255)


def test_a_message_that_cannot_be_encoded_drops_alone_and_is_logged_once(
    caplog: pytest.LogCaptureFixture,
) -> None:
    rec = Recorder()
    node = Node(1, 1, [rec])
    rec.send(heartbeat())
    rec.send(distance_sensor(70_000))  # max_distance is uint16
    rec.send(heartbeat())
    rec.send(distance_sensor(80_000))
    with caplog.at_level(logging.WARNING, logger="protocol.node"):
        out = node.datagrams_to_send(0.0)
    decoded = [Codec(255, 190).decode_datagram(data)[0].get_type() for data, _ in out]
    assert decoded == ["HEARTBEAT", "HEARTBEAT"]
    assert node.counters.unencodable == 2 and node.counters.sent == 2
    assert len([r for r in caplog.records if "DISTANCE_SENSOR" in r.getMessage()]) == 1


def test_a_repeated_frame_is_a_link_duplicate_and_is_dropped() -> None:
    rec = Recorder()
    node = Node(1, 1, [rec])
    gcs = Codec(255, 190)
    frame = gcs.encode(heartbeat())
    node.receive_datagram(frame, GCS, 0.0)
    node.receive_datagram(frame, GCS, 0.1)  # the link delivered it twice
    node.receive_datagram(gcs.encode(heartbeat()), GCS, 0.2)  # same content, next seq
    node.receive_datagram(Codec(255, 191).encode(heartbeat()), GCS, 0.3)  # other component
    assert len(rec.seen) == 3 and node.counters.duplicates == 1


def companion_and_autopilot() -> Node:
    """A GCS node that heard the autopilot (1, 1) and a companion (1, 191) on two ports."""
    gcs = Node(255, 190, [Recorder()])
    gcs.receive_datagram(Codec(1, 1).encode(heartbeat()), AUTOPILOT, 0.0)
    gcs.receive_datagram(Codec(1, 191).encode(heartbeat()), COMPANION, 0.1)
    return gcs


def test_unicast_goes_to_the_target_component_not_to_whoever_of_its_system_spoke_last() -> None:
    gcs = companion_and_autopilot()
    assert gcs.addresses_of(1, 1) == [AUTOPILOT]
    assert gcs.addresses_of(1, 191) == [COMPANION]
    rec = gcs.services[0]
    assert isinstance(rec, Recorder)
    rec.send(command(1, 1))
    rec.send(command(1, 0))  # any component of system 1: every address it was seen at
    rec.send(command(1, 154))  # a component never heard: the system's addresses
    dests = [dest for _, dest in gcs.datagrams_to_send(0.2)]
    assert dests == [AUTOPILOT, AUTOPILOT, COMPANION, AUTOPILOT, COMPANION]
    assert gcs.counters.sent == 3 and gcs.counters.datagrams_sent == 5


def test_two_stations_on_system_255_each_get_what_targets_their_component() -> None:
    vehicle = Node(1, 1, [rec := Recorder()])
    vehicle.receive_datagram(Codec(255, 190).encode(heartbeat()), GCS, 0.0)
    vehicle.receive_datagram(Codec(255, 191).encode(heartbeat()), OTHER_GCS, 0.1)
    rec.send(mavlink.MAVLink_mission_ack_message(255, 190, 0, 0))
    assert [dest for _, dest in vehicle.datagrams_to_send(0.2)] == [GCS]
    # Both stations as (255, 190), QGroundControl's and this station's default: both get it.
    vehicle.receive_datagram(Codec(255, 190).encode(heartbeat()), OTHER_GCS, 0.3)
    rec.send(mavlink.MAVLink_mission_ack_message(255, 190, 0, 0))
    assert sorted(dest for _, dest in vehicle.datagrams_to_send(0.4)) == sorted([GCS, OTHER_GCS])


def test_a_route_expires_with_the_peer_timeout() -> None:
    gcs = Node(255, 190, [Recorder()], peer_timeout_s=5.0)
    gcs.receive_datagram(Codec(1, 1).encode(heartbeat()), AUTOPILOT, 0.0)
    gcs.receive_datagram(Codec(1, 1).encode(heartbeat()), COMPANION, 4.0)  # moved port
    gcs.now_s = 4.5
    assert gcs.addresses_of(1, 1) == [AUTOPILOT, COMPANION]
    gcs.now_s = 6.0
    assert gcs.addresses_of(1, 1) == [COMPANION]


def test_a_frame_cut_across_two_datagrams_is_put_back_together() -> None:
    rec = Recorder()
    node = Node(1, 1, [rec])
    gcs = Codec(255, 190)
    first, second = gcs.encode(heartbeat()), gcs.encode(command(1, 1))
    data = first + second
    cut = len(first) + 7
    node.receive_datagram(data[:cut], GCS, 0.0)
    assert [m.get_type() for m in rec.seen] == ["HEARTBEAT"]
    node.receive_datagram(data[cut:], GCS, 0.01)
    assert [m.get_type() for m in rec.seen] == ["HEARTBEAT", "COMMAND_LONG"]
    assert node.counters.bad == 0


def test_a_tail_joins_only_its_own_senders_next_datagram_and_never_costs_a_frame() -> None:
    rec = Recorder()
    node = Node(1, 1, [rec])
    gcs = Codec(255, 190)
    frame = gcs.encode(command(1, 1))
    node.receive_datagram(frame[:5], GCS, 0.0)
    node.receive_datagram(frame[5:], OTHER_GCS, 0.0)  # another sender: no join
    assert rec.seen == []
    node.receive_datagram(b"\xfd\x30\x00", GCS, 0.1)  # a stale start after the first part
    node.receive_datagram(gcs.encode(heartbeat()), GCS, 0.2)
    assert [m.get_type() for m in rec.seen] == ["HEARTBEAT"]
    for port in range(2 * MAX_TAILS):
        node.receive_datagram(frame[:5], ("127.0.0.1", 20000 + port), 0.3)
    assert len(node._tails) == MAX_TAILS


def test_a_flood_of_new_addresses_evicts_the_peers_heard_longest_ago() -> None:
    node = Node(1, 1, [Recorder()])
    station = Codec(255, 190)
    for i in range(3 * MAX_PEERS):
        t = i * 0.001
        if i % 100 == 0:
            node.receive_datagram(station.encode(heartbeat()), GCS, t)
        node.receive_datagram(Codec(3, 190).encode(heartbeat()), ("10.0.0.1", 1024 + i), t)
    assert len(node.peers) == MAX_PEERS
    assert GCS in node.peers
    assert ("10.0.0.1", 1024) not in node.peers
    assert ("10.0.0.1", 1024 + 3 * MAX_PEERS - 1) in node.peers


def test_a_message_for_a_system_claimed_from_many_ports_goes_to_its_few_latest() -> None:
    rec = Recorder()
    node = Node(1, 1, [rec])
    ports = [("10.0.0.1", 2000 + i) for i in range(5 * MAX_SOURCE_ADDRESSES)]
    for i, port in enumerate(ports):
        node.receive_datagram(Codec(255, 190).encode(heartbeat()), port, i * 0.01)
    node.receive_datagram(Codec(255, 190).encode(command(1, 1)), GCS, 1.0)
    rec.send(mavlink.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190))
    dests = [dest for _, dest in node.datagrams_to_send(1.0)]
    assert len(dests) == MAX_SOURCE_ADDRESSES
    assert GCS in dests and ports[-1] in dests and ports[0] not in dests


def test_sources_from_every_system_and_component_stay_capped_and_routing_follows() -> None:
    node = Node(1, 1, [Recorder()])
    t = 0.0
    for system_id in range(1, 255):
        for component_id in range(0, 256, 16):
            t += 0.001
            addr = ("10.0.0.1", system_id << 8 | component_id)
            node.receive_datagram(Codec(system_id, component_id).encode(heartbeat()), addr, t)
    assert len(node._sources) == MAX_SOURCES
    assert sum(map(len, node._sources_of_system.values())) == MAX_SOURCES
    assert node.addresses_of(1) == []  # heard longest ago: forgotten
    assert node.addresses_of(254, 240) == [("10.0.0.1", 254 << 8 | 240)]


def vfr_hud() -> MAVLinkMessage:
    return mavlink.MAVLink_vfr_hud_message(40.0, 40.0, 90, 50, 1228.65, 0.0)


def test_a_frame_no_service_handles_is_counted_and_makes_a_peer_but_is_not_decoded(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    log: list[str] = []
    node = Node(255, 190, [Heartbeats(log, "a")])
    vehicle = Codec(1, 1)
    node.receive_datagram(vehicle.encode(heartbeat()), AUTOPILOT, 0.0)
    decoded: list[int] = []
    real_decode = node.codec._decode

    def counting_decode(frame: bytearray) -> MAVLinkMessage:
        decoded.append(frame[7])
        return real_decode(frame)

    monkeypatch.setattr(node.codec, "_decode", counting_decode)
    datagram = vehicle.encode(vfr_hud()) + vehicle.encode(heartbeat())
    node.receive_datagram(datagram, OTHER_GCS, 1.0)
    assert decoded == [mavlink.MAVLINK_MSG_ID_HEARTBEAT]  # the VFR_HUD was only checked
    assert log == ["a", "a"]
    assert (node.counters.ignored, node.counters.received, node.counters.bad) == (1, 2, 0)
    node.receive_datagram(vehicle.encode(vfr_hud()), COMPANION, 2.0)
    assert set(node.peers) == {AUTOPILOT, OTHER_GCS, COMPANION}


def test_an_ignored_frame_with_a_bad_crc_is_bad_and_the_frame_behind_it_still_comes() -> None:
    log: list[str] = []
    node = Node(255, 190, [Heartbeats(log, "a")])
    vehicle = Codec(1, 1)
    hud = bytearray(vehicle.encode(vfr_hud()))
    hud[-1] ^= 0xFF
    node.receive_datagram(bytes(hud) + vehicle.encode(heartbeat()), AUTOPILOT, 0.0)
    assert log == ["a"]
    assert node.counters.ignored == 0 and node.counters.bad >= 1


def test_a_service_added_later_gets_the_type_that_was_ignored_before() -> None:
    node = Node(255, 190, [Heartbeats([], "a")])
    vehicle = Codec(1, 1)
    node.receive_datagram(vehicle.encode(vfr_hud()), AUTOPILOT, 0.0)
    everything = Recorder()
    node.add_service(everything)
    node.receive_datagram(vehicle.encode(vfr_hud()), AUTOPILOT, 0.1)
    assert [m.get_type() for m in everything.seen] == ["VFR_HUD"]
    assert node.counters.ignored == 1


def test_a_keyed_node_ignores_nothing() -> None:
    key = key_from_text("ignore")
    node = Node(255, 190, [Heartbeats([], "a")], signing=SigningSession(key))
    vehicle = Codec(1, 1, SigningSession(key))
    node.receive_datagram(vehicle.encode(vfr_hud(), 1.8e9), AUTOPILOT, 0.0)
    assert node.counters.ignored == 0 and node.counters.signed == 1
