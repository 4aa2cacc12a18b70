"""Heartbeat twins: 1 Hz emitter; watchdog loses a peer after 3 s of silence."""

from __future__ import annotations

from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.heartbeat import HeartbeatEmitter, LinkWatchdog, PeerFound, PeerLost


def heartbeat_from(system_id: int, component_id: int = 1) -> MAVLinkMessage:
    hb = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_HELICOPTER, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 3, 3
    )
    (msg,) = Codec(255, 190).decode_datagram(Codec(system_id, component_id).encode(hb))
    return msg


def run_emitter(emitter: HeartbeatEmitter, until_s: float, step_s: float = 0.05) -> list[float]:
    sent_at = []
    t = 0.0
    while t <= until_s + 1e-9:
        timer = emitter.get_timer()
        if timer is not None and timer <= t:
            emitter.handle_timer(t)
            sent_at += [t] * len(emitter.take_messages())
        t = round(t + step_s, 9)
    return sent_at


def test_vehicle_heartbeat_is_helicopter_generic_once_per_second() -> None:
    emitter = HeartbeatEmitter()
    sent_at = run_emitter(emitter, 10.0)
    assert sent_at == [float(i) for i in range(11)]
    hb = emitter.build()
    assert hb.type == mavlink.MAV_TYPE_HELICOPTER
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
    assert hb.mavlink_version == 3


def test_heartbeat_fields_follow_the_owner() -> None:
    emitter = HeartbeatEmitter(system_status=mavlink.MAV_STATE_STANDBY)
    emitter.base_mode = mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    emitter.system_status = mavlink.MAV_STATE_ACTIVE
    emitter.send_now(0.3)
    (hb,) = emitter.take_messages()
    assert hb.base_mode == mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    assert hb.system_status == mavlink.MAV_STATE_ACTIVE
    assert emitter.get_timer() == 1.3


def test_emitter_does_not_burst_after_a_stall() -> None:
    emitter = HeartbeatEmitter()
    emitter.handle_timer(0.0)
    emitter.handle_timer(7.5)  # woken late: one beat, not eight
    assert len(emitter.take_messages()) == 2
    assert emitter.get_timer() == 8.5


def test_peer_found_on_first_heartbeat() -> None:
    dog = LinkWatchdog()
    dog.handle_message(heartbeat_from(2), 10.0)
    (event,) = dog.take_events()
    assert event == PeerFound(
        2, 1, mavlink.MAV_TYPE_HELICOPTER, mavlink.MAV_AUTOPILOT_GENERIC, 10.0
    )
    assert dog.is_alive(2, 1)


def test_peer_lost_after_three_seconds_of_silence_then_found() -> None:
    dog = LinkWatchdog()
    for t in (0.0, 1.0, 2.0):
        dog.handle_message(heartbeat_from(2), t)
    dog.take_events()
    assert dog.get_timer() == 5.0
    dog.handle_timer(4.9)
    assert dog.take_events() == [] and dog.is_alive(2)
    dog.handle_timer(5.0)
    assert dog.take_events() == [PeerLost(2, 1, 2.0, 5.0)]
    assert not dog.is_alive(2) and dog.get_timer() is None
    dog.handle_message(heartbeat_from(2), 9.0)
    (found,) = dog.take_events()
    assert isinstance(found, PeerFound) and found.now_s == 9.0


def test_steady_heartbeats_keep_a_peer_alive() -> None:
    dog = LinkWatchdog()
    for i in range(20):
        dog.handle_message(heartbeat_from(3), float(i))
        dog.handle_timer(float(i) + 0.5)
    events = dog.take_events()
    assert len(events) == 1 and isinstance(events[0], PeerFound)


def test_peers_are_told_apart_by_system_and_component() -> None:
    dog = LinkWatchdog()
    dog.handle_message(heartbeat_from(1, 1), 0.0)
    dog.handle_message(heartbeat_from(1, 100), 0.0)
    dog.handle_message(heartbeat_from(2, 1), 2.0)
    assert len(dog.take_events()) == 3
    dog.handle_timer(3.0)
    lost = dog.take_events()
    assert {(e.system_id, e.component_id) for e in lost} == {(1, 1), (1, 100)}
    assert [p.system_id for p in dog.alive()] == [2]
