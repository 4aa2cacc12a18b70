"""Stream scheduler: default rates, SET_MESSAGE_INTERVAL, MAVProxy's REQUEST_DATA_STREAM."""

from __future__ import annotations

import pytest

from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.node import Node
from protocol.streams import StreamScheduler, StreamsDue

GPI = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
ATT = mavlink.MAVLINK_MSG_ID_ATTITUDE
SYS = mavlink.MAVLINK_MSG_ID_SYS_STATUS
SENSOR = mavlink.MAVLINK_MSG_ID_PRIMARY_SENSOR
PROX = mavlink.MAVLINK_MSG_ID_PROXIMITY_STATE
VFR = mavlink.MAVLINK_MSG_ID_VFR_HUD


def vehicle_streams() -> StreamScheduler:
    return StreamScheduler({GPI: 5.0, ATT: 10.0, SYS: 1.0, SENSOR: 5.0, PROX: 5.0, VFR: 0.0})


def count_due(s: StreamScheduler, start_s: float, end_s: float, step_s: float = 0.01) -> dict:
    counts: dict[int, int] = {}
    n = round((end_s - start_s) / step_s)
    for i in range(n):
        for msg_id in s.due(start_s + i * step_s):
            counts[msg_id] = counts.get(msg_id, 0) + 1
    return counts


def request_data_stream(stream_id: int, rate_hz: int, start: int) -> MAVLinkMessage:
    return mavlink.MAVLink_request_data_stream_message(1, 1, stream_id, rate_hz, start)


def test_default_rates_are_kept() -> None:
    counts = count_due(vehicle_streams(), 0.0, 10.0)
    assert counts == {GPI: 50, ATT: 100, SYS: 10, SENSOR: 50, PROX: 50}


def test_set_message_interval_changes_rate() -> None:
    s = vehicle_streams()
    assert s.set_message_interval(GPI, 50_000, 0.0)  # 20 Hz
    assert s.rate_hz(GPI) == 20.0 and s.interval_us(GPI) == 50_000
    assert count_due(s, 0.0, 1.0)[GPI] == 20


def test_interval_minus_one_disables_and_zero_restores_the_default() -> None:
    s = vehicle_streams()
    assert s.set_message_interval(ATT, -1, 0.0)
    assert s.rate_hz(ATT) == 0.0 and s.interval_us(ATT) == -1
    assert ATT not in count_due(s, 0.0, 1.0)
    assert s.set_message_interval(ATT, 0, 1.0)
    assert s.rate_hz(ATT) == 10.0


def test_a_message_the_vehicle_cannot_build_is_refused() -> None:
    s = vehicle_streams()
    assert not s.set_message_interval(mavlink.MAVLINK_MSG_ID_RAW_IMU, 100_000, 0.0)
    assert not s.set_message_interval(GPI, -5, 0.0)
    assert s.interval_us(mavlink.MAVLINK_MSG_ID_RAW_IMU) == 0


def test_request_data_stream_sets_the_rate_of_its_group() -> None:
    s = vehicle_streams()
    s.handle_message(request_data_stream(mavlink.MAV_DATA_STREAM_POSITION, 2, 1), 0.0)
    assert s.rate_hz(GPI) == 2.0 and s.rate_hz(ATT) == 10.0
    s.handle_message(request_data_stream(mavlink.MAV_DATA_STREAM_EXTRA2, 4, 1), 0.0)
    assert s.rate_hz(VFR) == 4.0  # off by default, available: switched on
    s.handle_message(request_data_stream(mavlink.MAV_DATA_STREAM_POSITION, 2, 0), 0.0)
    assert s.rate_hz(GPI) == 0.0


def test_request_all_streams_leaves_the_search_sensors_alone() -> None:
    s = vehicle_streams()
    s.handle_message(request_data_stream(mavlink.MAV_DATA_STREAM_ALL, 4, 1), 0.0)  # MAVProxy
    assert s.rate_hz(GPI) == s.rate_hz(ATT) == s.rate_hz(SYS) == s.rate_hz(VFR) == 4.0
    assert s.rate_hz(SENSOR) == 5.0 and s.rate_hz(PROX) == 5.0


def test_timer_is_the_next_due_time() -> None:
    s = StreamScheduler({GPI: 2.0, SYS: 1.0}, start_s=10.0)
    assert s.get_timer() == 10.0
    assert s.due(10.0) == sorted([GPI, SYS])
    assert s.get_timer() == 10.5
    assert s.due(10.5) == [GPI]
    assert s.get_timer() == 11.0
    assert StreamScheduler({GPI: 0.0}).get_timer() is None


def test_hosted_in_a_node_it_builds_and_sends_what_is_due() -> None:
    def build(msg_id: int, now_s: float) -> MAVLinkMessage | None:
        if msg_id == SYS:
            return None  # the vehicle may skip one
        return mavlink.MAVLink_global_position_int_message(
            int(now_s * 1000), 0, 0, 0, 0, 0, 0, 0, 0
        )

    node = Node(1, 1, [StreamScheduler({GPI: 1.0, SYS: 1.0}, build)])
    sent = []
    for t in (0.0, 0.5, 1.0, 2.0):
        if (node.get_timer() or 0.0) <= t:
            node.handle_timer(t)
        sent += node.datagrams_to_send(t)
    types = [Codec(255, 190).decode_datagram(data)[0].get_type() for data, _ in sent]
    assert types == ["GLOBAL_POSITION_INT"] * 3


def test_without_a_builder_it_raises_streams_due() -> None:
    s = StreamScheduler({GPI: 1.0})
    s.handle_timer(0.0)
    assert s.take_events() == [StreamsDue((GPI,), 0.0)]
    assert s.get_timer() == 1.0


def test_a_late_now_yields_each_due_stream_once_then_restarts_its_schedule() -> None:
    s = StreamScheduler({GPI: 10.0})
    assert s.due(0.0) == [GPI]
    assert s.due(5.0) == [GPI]  # 49 periods missed: one message, no burst
    assert s.due(5.05) == []
    assert s.get_timer() == pytest.approx(5.1)


def test_served_at_each_deadline_in_turn_a_late_host_still_gets_every_message() -> None:
    # A fleet under speedup wakes late and serves deadline by deadline: the rate holds
    # in simulated time and each message carries its own scheduled time.
    stamps: list[float] = []

    def build(msg_id: int, now_s: float) -> MAVLinkMessage:
        stamps.append(now_s)
        return mavlink.MAVLink_global_position_int_message(0, 0, 0, 0, 0, 0, 0, 0, 0)

    s = StreamScheduler({GPI: 10.0}, build)
    for wake_s in (0.0, 0.35, 1.0):  # woke 250 ms, then 650 ms late
        while (deadline := s.get_timer()) is not None and deadline <= wake_s + 1e-9:
            s.handle_timer(deadline)
    assert stamps == pytest.approx([0.1 * i for i in range(11)])
    assert s.get_timer() == pytest.approx(1.1)


def test_a_phase_delays_each_streams_first_message_by_that_fraction_of_its_interval() -> None:
    s = StreamScheduler({GPI: 10.0, SYS: 1.0, VFR: 0.0}, phase=0.5, start_s=2.0)
    assert s.get_timer() == pytest.approx(2.05)
    assert s.due(2.05) == [GPI]
    assert s.due(2.5) == [SYS, GPI]  # GPI at 2.15 .. 2.45 missed: once, no burst
    assert count_due(s, 3.0, 13.0) == {GPI: 100, SYS: 10}
