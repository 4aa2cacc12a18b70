"""The station's mission clients as one service: each message to its sender's client."""

from __future__ import annotations

from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.mission_client import Operation, TransferDone
from protocol.mission_clients import MissionClientPool
from protocol.mission_items import MissionItem

m = mavlink


def from_vehicle(msg: MAVLinkMessage, sysid: int, compid: int = 1) -> MAVLinkMessage:
    (decoded,) = Codec(sysid, compid).decode_datagram(Codec(sysid, compid).encode(msg))
    return decoded


def item(seq: int) -> MissionItem:
    return MissionItem.waypoint(
        seq, 55.87, -4.28, 1228.65, acceptance_radius_m=200.0, current=seq == 0
    )


def test_a_message_goes_to_its_senders_client_and_only_busy_clients_have_timers() -> None:
    pool = MissionClientPool(255, 190)
    for sysid in range(1, 201):
        pool.add(sysid)
    assert pool.get_timer() is None
    pool.upload(7, [item(0)], 0.0)
    (count,) = pool.take_messages()
    assert count.get_type() == "MISSION_COUNT" and count.target_system == 7
    assert pool.get_timer() is not None
    # The vehicle asks for item 0, then accepts; vehicle 8's ACK (and one from 7's
    # companion computer) concern no transfer.
    pool.handle_message(from_vehicle(m.MAVLink_mission_ack_message(255, 190, 0, 0), 8), 0.1)
    pool.handle_message(from_vehicle(m.MAVLink_mission_ack_message(255, 190, 0, 0), 7, 191), 0.1)
    assert pool.take_events() == []
    pool.handle_message(from_vehicle(m.MAVLink_mission_request_int_message(255, 190, 0, 0), 7), 0.2)
    (sent,) = pool.take_messages()
    assert sent.get_type() == "MISSION_ITEM_INT" and sent.target_system == 7
    pool.handle_message(from_vehicle(m.MAVLink_mission_ack_message(255, 190, 0, 0), 7), 0.3)
    ((sysid, done),) = [(s, e) for s, e in pool.take_events() if isinstance(e, TransferDone)]
    assert sysid == 7 and done.ok
    assert done.operation is Operation.UPLOAD
    assert pool.get_timer() is None


def test_an_unanswered_upload_is_retried_on_the_pools_timer_and_then_fails() -> None:
    pool = MissionClientPool(255, 190)
    pool.add(3)
    pool.upload(3, [item(0)], 0.0)
    sends = 0
    while (deadline := pool.get_timer()) is not None:
        pool.handle_timer(deadline)
        sends += len(pool.take_messages())
    ((sysid, done),) = [(s, e) for s, e in pool.take_events() if isinstance(e, TransferDone)]
    assert sysid == 3 and not done.ok and sends >= 1
