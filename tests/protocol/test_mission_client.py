"""Mission client (GCS side), as a spec: the cases of MAVSDK's transfer client tests.

Pure: messages go in through real MAVLink 2 frames (``Wire``), time is
injected, nothing sleeps. ``retries`` is the number of re-sends after the
first send (the protocol's "Retries (max): 5"), so a message is sent at most
``retries + 1`` times.
"""

from __future__ import annotations

import math

import pytest
from test_mission_harness import Wire, make_items, of_type

from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.mission_client import (
    CurrentReported,
    ItemReached,
    MissionClient,
    MissionResult,
    Operation,
    TransferDone,
    TransferProgress,
)
from protocol.mission_items import MissionItem

RETRIES = 5
TIMEOUT_S = 1.5
ITEM_TIMEOUT_S = 0.25

wire = Wire()


def new_client(**kw: object) -> MissionClient:
    return MissionClient(1, 1, own_system_id=245, own_component_id=190, **kw)  # type: ignore[arg-type]


def request_int(seq: int, mission_type: int = 0) -> MAVLinkMessage:
    return wire.from_vehicle(
        mavlink.MAVLink_mission_request_int_message(245, 190, seq, mission_type)
    )


def request_legacy(seq: int, mission_type: int = 0) -> MAVLinkMessage:
    return wire.from_vehicle(mavlink.MAVLink_mission_request_message(245, 190, seq, mission_type))


def ack(code: int, mission_type: int = 0) -> MAVLinkMessage:
    return wire.from_vehicle(mavlink.MAVLink_mission_ack_message(245, 190, code, mission_type))


def count(n: int, mission_type: int = 0) -> MAVLinkMessage:
    return wire.from_vehicle(mavlink.MAVLink_mission_count_message(245, 190, n, mission_type))


def item_msg(item: MissionItem) -> MAVLinkMessage:
    return wire.from_vehicle(item.to_message(245, 190))


def current_msg(seq: int, total: int = 3) -> MAVLinkMessage:
    return wire.from_vehicle(mavlink.MAVLink_mission_current_message(seq, total, 3, 0))


def done(client: MissionClient) -> list[TransferDone]:
    return [e for e in client.take_events() if isinstance(e, TransferDone)]


def expire(client: MissionClient) -> float:
    """Run the client's timer at its deadline; returns that time."""
    t = client.get_timer()
    assert t is not None
    client.handle_timer(t)
    return t


def is_item(msg: MAVLinkMessage, item: MissionItem) -> bool:
    return (
        msg.get_type() == "MISSION_ITEM_INT"
        and (msg.target_system, msg.target_component) == (1, 1)
        and MissionItem.from_message(msg) == item
    )


# -- upload: the work item checks its input ----------------------------------------------
def test_upload_mission_does_complain_about_wrong_sequence() -> None:
    client = new_client()
    items = make_items(2)
    client.upload([items[0], items[1].with_seq(2)], 0.0)
    assert [e.result for e in done(client)] == [MissionResult.INVALID_SEQUENCE]
    assert client.take_messages() == []
    assert not client.busy


def test_upload_mission_does_complain_about_inconsistent_mission_types_in_api() -> None:
    client = new_client()
    fence = [
        MissionItem(i, mission_type=mavlink.MAV_MISSION_TYPE_FENCE, current=i == 0)
        for i in range(3)
    ]
    client.upload(fence, 0.0)  # items are fence, the operation is a mission
    assert [e.result for e in done(client)] == [MissionResult.MISSION_TYPE_NOT_CONSISTENT]


def test_upload_mission_does_complain_about_inconsistent_mission_types_in_items() -> None:
    client = new_client()
    items = make_items(3)
    items[1] = MissionItem(1, mission_type=mavlink.MAV_MISSION_TYPE_FENCE)
    client.upload(items, 0.0)
    assert [e.result for e in done(client)] == [MissionResult.MISSION_TYPE_NOT_CONSISTENT]


def test_upload_mission_does_complain_about_no_current() -> None:
    client = new_client()
    items = make_items(3)
    items[0] = items[0].with_seq(0, current=False)
    client.upload(items, 0.0)
    assert [e.result for e in done(client)] == [MissionResult.CURRENT_INVALID]


def test_upload_mission_does_complain_about_two_currents() -> None:
    client = new_client()
    items = make_items(3)
    items[1] = items[1].with_seq(1, current=True)
    client.upload(items, 0.0)
    assert [e.result for e in done(client)] == [MissionResult.CURRENT_INVALID]
    assert client.take_messages() == []


# -- upload: count -----------------------------------------------------------------------
def test_upload_mission_sends_count() -> None:
    client = new_client()
    client.upload(make_items(2), 0.0)
    (msg,) = client.take_messages()
    assert msg.get_type() == "MISSION_COUNT"
    assert (msg.target_system, msg.target_component, msg.count, msg.mission_type) == (1, 1, 2, 0)
    assert client.get_timer() == pytest.approx(TIMEOUT_S)


def test_upload_mission_resends_count() -> None:
    client = new_client()
    client.upload(make_items(2), 0.0)
    client.take_messages()
    client.handle_timer(TIMEOUT_S * 0.9)
    assert client.take_messages() == []
    client.handle_timer(TIMEOUT_S * 1.1)
    assert [m.get_type() for m in client.take_messages()] == ["MISSION_COUNT"]
    assert done(client) == []


def test_upload_mission_timeout_after_send_count() -> None:
    client = new_client()
    client.upload(make_items(2), 0.0)
    sent = client.take_messages()
    for _ in range(RETRIES):
        expire(client)
        sent += client.take_messages()
    assert len(of_type(sent, "MISSION_COUNT")) == RETRIES + 1
    assert done(client) == []
    expire(client)
    (result,) = done(client)
    assert result.result is MissionResult.TIMEOUT
    assert result.resends == RETRIES
    assert client.get_timer() is None and not client.busy


def test_once_a_round_trip_is_known_a_lost_count_is_sent_again_after_a_few_of_them() -> None:
    # Over a 50 ms link losing 20 % each way, every lost COUNT or final ACK left the
    # transfer idle for the whole 1.5 s: a median 2-item upload took 0.86 s, not 0.6.
    client = new_client()
    client.upload(make_items(1), 0.0)
    client.handle_message(request_int(0), 0.1)
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.2)
    assert [e.result for e in done(client)] == [MissionResult.SUCCESS]
    client.upload(make_items(1), 1.0)
    client.take_messages()
    wait_s = client.get_timer() - 1.0  # type: ignore[operator]
    assert 0.2 <= wait_s < 0.5
    t = expire(client)  # this COUNT was lost: sent again, then waited for twice as long
    assert of_type(client.take_messages(), "MISSION_COUNT")
    assert client.get_timer() == pytest.approx(t + 2 * wait_s)
    # The answer to a COUNT sent twice measures nothing (it may answer the first).
    srtt_s = client.rtt.srtt_s
    client.handle_message(request_int(0), t + 0.05)
    assert client.rtt.srtt_s == srtt_s


def test_upload_empty_mission_sends_count_zero_and_succeeds_on_ack() -> None:
    # MAVSDK refuses an empty upload (NoMissionAvailable); the protocol says an
    # upload of 0 items clears the mission, so this client sends MISSION_COUNT 0.
    client = new_client()
    client.upload([], 0.0)
    (msg,) = client.take_messages()
    assert (msg.get_type(), msg.count) == ("MISSION_COUNT", 0)
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.1)
    assert [e.result for e in done(client)] == [MissionResult.SUCCESS]
    assert client.known_count == 0


# -- upload: items -----------------------------------------------------------------------
def test_upload_mission_sends_mission_items() -> None:
    client = new_client()
    items = make_items(2)
    client.upload(items, 0.0)
    client.take_messages()
    client.handle_message(request_int(0), 0.1)
    (m0,) = client.take_messages()
    assert is_item(m0, items[0])
    client.handle_message(request_int(1), 0.2)
    (m1,) = client.take_messages()
    assert is_item(m1, items[1])
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.3)
    (result,) = done(client)
    assert result.result is MissionResult.SUCCESS and result.ok
    assert result.operation is Operation.UPLOAD and result.items == tuple(items)
    # No timeout fires later.
    client.handle_timer(10.0)
    assert client.take_messages() == [] and done(client) == []
    assert not client.busy


def test_upload_mission_resends_mission_items() -> None:
    client = new_client()
    items = make_items(2)
    client.upload(items, 0.0)
    client.take_messages()
    client.handle_message(request_int(0), 0.1)
    client.handle_message(request_int(0), 0.2)  # 0 again, in case it had not arrived
    sent = client.take_messages()
    assert len(sent) == 2 and all(is_item(m, items[0]) for m in sent)
    client.handle_message(request_int(1), 0.3)
    (m1,) = client.take_messages()
    assert is_item(m1, items[1])
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.4)
    (result,) = done(client)
    assert result.result is MissionResult.SUCCESS and result.resends == 1


def test_upload_mission_resends_mission_items_but_gives_up_after_some_retries() -> None:
    client = new_client()
    items = make_items(2)
    client.upload(items, 0.0)
    client.take_messages()
    for i in range(RETRIES + 1):
        client.handle_message(request_int(0), 0.1 * i)
    sent = client.take_messages()
    assert len(sent) == RETRIES + 1 and all(is_item(m, items[0]) for m in sent)
    assert done(client) == []
    client.handle_message(request_int(0), 1.0)
    (result,) = done(client)
    assert result.result is MissionResult.TIMEOUT
    # The vehicle is told to drop the upload.
    (cancel,) = client.take_messages()
    assert (cancel.get_type(), cancel.type) == (
        "MISSION_ACK",
        mavlink.MAV_MISSION_OPERATION_CANCELLED,
    )


def test_upload_mission_ack_arrives_too_early_is_ignored() -> None:
    client = new_client()
    items = make_items(2)
    client.upload(items, 0.0)
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.05)  # before any item
    client.handle_message(request_int(0), 0.1)
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.2)  # item 1 never requested
    assert done(client) == [] and client.busy
    client.handle_message(request_int(1), 0.3)
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.4)
    (result,) = done(client)
    assert result.result is MissionResult.SUCCESS


def test_a_late_copy_of_the_final_ack_does_not_end_the_next_queued_upload() -> None:
    client = new_client()
    first, second = make_items(1), make_items(2)
    client.upload(first, 0.0)
    token = client.upload(second, 0.0)
    client.handle_message(request_int(0), 0.1)
    final = ack(mavlink.MAV_MISSION_ACCEPTED)
    client.handle_message(final, 0.2)
    assert [d.result for d in done(client)] == [MissionResult.SUCCESS]
    client.take_messages()
    client.handle_message(final, 0.3)  # the link's copy, behind other frames
    assert done(client) == []
    client.handle_message(request_int(0), 0.4)
    client.handle_message(request_int(1), 0.5)
    client.handle_message(final, 0.6)  # even once an ACK is due, the copy is not it
    assert done(client) == []
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.7)
    (result,) = done(client)
    assert result.token == token and result.result is MissionResult.SUCCESS


NACKS = [
    (mavlink.MAV_MISSION_ERROR, MissionResult.PROTOCOL_ERROR),
    (mavlink.MAV_MISSION_UNSUPPORTED_FRAME, MissionResult.UNSUPPORTED_FRAME),
    (mavlink.MAV_MISSION_UNSUPPORTED, MissionResult.UNSUPPORTED),
    (mavlink.MAV_MISSION_NO_SPACE, MissionResult.NO_SPACE),
    (mavlink.MAV_MISSION_INVALID, MissionResult.INVALID_PARAM),
    (mavlink.MAV_MISSION_INVALID_PARAM1, MissionResult.INVALID_PARAM),
    (mavlink.MAV_MISSION_INVALID_PARAM2, MissionResult.INVALID_PARAM),
    (mavlink.MAV_MISSION_INVALID_PARAM3, MissionResult.INVALID_PARAM),
    (mavlink.MAV_MISSION_INVALID_PARAM4, MissionResult.INVALID_PARAM),
    (mavlink.MAV_MISSION_INVALID_PARAM5_X, MissionResult.INVALID_PARAM),
    (mavlink.MAV_MISSION_INVALID_PARAM6_Y, MissionResult.INVALID_PARAM),
    (mavlink.MAV_MISSION_INVALID_PARAM7, MissionResult.INVALID_PARAM),
    (mavlink.MAV_MISSION_INVALID_SEQUENCE, MissionResult.INVALID_SEQUENCE),
    (mavlink.MAV_MISSION_DENIED, MissionResult.DENIED),
    (mavlink.MAV_MISSION_OPERATION_CANCELLED, MissionResult.CANCELLED),
]


@pytest.mark.parametrize(("nack", "expected"), NACKS)
def test_upload_mission_nacks_are_handled(nack: int, expected: MissionResult) -> None:
    client = new_client()
    client.upload(make_items(2), 0.0)
    client.handle_message(request_int(0), 0.1)
    client.take_messages()
    client.handle_message(ack(nack), 0.2)
    (result,) = done(client)
    assert result.result is expected and result.mav_result == nack
    assert client.take_messages() == [] and not client.busy


def test_upload_mission_nack_to_the_count_is_handled() -> None:
    client = new_client()
    client.upload(make_items(2), 0.0)
    client.handle_message(ack(mavlink.MAV_MISSION_NO_SPACE), 0.1)
    assert [e.result for e in done(client)] == [MissionResult.NO_SPACE]


def test_upload_mission_timeout_not_triggered_during_transfer() -> None:
    client = new_client()
    items = make_items(3)
    client.upload(items, 0.0)
    t = 0.0
    for seq in range(3):
        t += TIMEOUT_S * 0.8  # almost use up the timeout in each cycle
        client.handle_timer(t)
        client.handle_message(request_int(seq), t)
    client.handle_timer(t + TIMEOUT_S * 0.8)
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), t + TIMEOUT_S * 0.8)
    (result,) = done(client)
    assert result.result is MissionResult.SUCCESS and result.resends == 0


def test_upload_mission_timeout_after_send_mission_item() -> None:
    client = new_client()
    items = make_items(2)
    client.upload(items, 0.0)
    client.handle_message(request_int(0), 0.1)
    client.take_messages()
    # A single timeout does not end it: the last item goes out again.
    expire(client)
    assert done(client) == []
    assert all(is_item(m, items[0]) for m in client.take_messages())
    for _ in range(RETRIES):
        expire(client)
    (result,) = done(client)
    assert result.result is MissionResult.TIMEOUT
    # A later (wrong) ACK is ignored.
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 99.0)
    assert done(client) == [] and not client.busy


def test_an_upload_the_vehicle_stopped_answering_starts_again_from_the_count() -> None:
    # A vehicle that gave the upload up (its CANCELLED lost) ignores items: the client sent
    # its item five more times, 1.5 s apart, and failed the plan after 9 s.
    client = new_client()
    items = make_items(2)
    client.upload(items, 0.0)
    client.handle_message(request_int(0), 0.1)
    client.take_messages()
    for _ in range(2):
        expire(client)
        assert all(is_item(m, items[0]) for m in client.take_messages())
    expire(client)
    assert [m.get_type() for m in client.take_messages()] == ["MISSION_COUNT"]
    t = client.get_timer()
    assert t is not None
    for seq in range(2):
        client.handle_message(request_int(seq), t)
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), t)
    (result,) = done(client)
    assert result.ok and result.resends == 3


def test_upload_mission_resends_last_item_when_the_ack_is_lost() -> None:
    client = new_client()
    items = make_items(2)
    client.upload(items, 0.0)
    client.handle_message(request_int(0), 0.1)
    client.handle_message(request_int(1), 0.2)
    client.take_messages()
    t = expire(client)  # the vehicle's ACK never came
    (again,) = client.take_messages()
    assert is_item(again, items[1])
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), t + 0.01)
    assert [e.result for e in done(client)] == [MissionResult.SUCCESS]


def test_upload_mission_does_not_crash_on_random_messages() -> None:
    client = new_client()
    client.handle_message(request_int(0), 0.0)
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.1)
    client.handle_message(count(4), 0.2)
    client.handle_message(item_msg(make_items(1)[0]), 0.3)
    client.handle_timer(10.0)
    assert client.take_messages() == [] and done(client) == []
    assert not client.busy


def test_upload_mission_can_be_cancelled() -> None:
    client = new_client()
    token = client.upload(make_items(2), 0.0)
    client.handle_message(request_int(0), 0.1)
    client.take_messages()
    assert client.cancel(0.2)
    (cancel,) = client.take_messages()
    assert cancel.get_type() == "MISSION_ACK"
    assert (cancel.target_system, cancel.target_component) == (1, 1)
    assert (cancel.type, cancel.mission_type) == (mavlink.MAV_MISSION_OPERATION_CANCELLED, 0)
    (result,) = done(client)
    assert (result.token, result.result) == (token, MissionResult.CANCELLED)
    # No timeout later.
    client.handle_timer(10.0)
    assert client.take_messages() == [] and done(client) == [] and not client.busy


def test_upload_mission_answers_legacy_request_with_mission_item_int() -> None:
    # MAVSDK NACKs a MISSION_REQUEST from PX4; the protocol says implementations
    # must serve MISSION_REQUEST too, so this client answers with MISSION_ITEM_INT.
    client = new_client()
    items = make_items(1)
    client.upload(items, 0.0)
    client.take_messages()
    client.handle_message(request_legacy(0), 0.1)
    (msg,) = client.take_messages()
    assert is_item(msg, items[0])
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.2)
    assert [e.result for e in done(client)] == [MissionResult.SUCCESS]


def test_upload_mission_with_progress() -> None:
    client = new_client()
    client.upload(make_items(2), 0.0)
    client.handle_message(request_int(0), 0.1)
    client.handle_message(request_int(1), 0.2)
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.3)
    events = client.take_events()
    progress = [(e.done, e.total) for e in events if isinstance(e, TransferProgress)]
    assert progress == [(1, 2), (2, 2), (2, 2)]
    assert isinstance(events[-1], TransferDone) and events[-1].ok


def test_upload_mission_ignores_requests_from_other_systems_and_for_other_gcs() -> None:
    client = new_client()
    client.upload(make_items(2), 0.0)
    client.take_messages()
    other_vehicle = Wire().carry(
        mavlink.MAVLink_mission_request_int_message(245, 190, 0, 0), (246, 190)
    )
    for_other_gcs = wire.from_vehicle(mavlink.MAVLink_mission_request_int_message(246, 190, 0, 0))
    client.handle_message(other_vehicle, 0.1)
    client.handle_message(for_other_gcs, 0.1)
    client.handle_message(
        wire.from_vehicle(mavlink.MAVLink_mission_ack_message(246, 190, 0, 0)), 0.2
    )
    assert client.take_messages() == [] and done(client) == []


# -- download ------------------------------------------------------------------------------
def test_download_mission_sends_request_list() -> None:
    client = new_client()
    client.download(0.0)
    (msg,) = client.take_messages()
    assert msg.get_type() == "MISSION_REQUEST_LIST"
    assert (msg.target_system, msg.target_component, msg.mission_type) == (1, 1, 0)


def test_download_mission_resends_request_list() -> None:
    client = new_client()
    client.download(0.0)
    client.take_messages()
    client.handle_timer(TIMEOUT_S * 1.1)
    assert [m.get_type() for m in client.take_messages()] == ["MISSION_REQUEST_LIST"]


def test_download_mission_resends_request_list_but_gives_up_after_some_retries() -> None:
    client = new_client()
    client.download(0.0)
    sent = client.take_messages()
    for _ in range(RETRIES):
        expire(client)
        sent += client.take_messages()
    assert len(of_type(sent, "MISSION_REQUEST_LIST")) == RETRIES + 1
    assert done(client) == []
    expire(client)
    assert [e.result for e in done(client)] == [MissionResult.TIMEOUT]
    assert not client.busy


def test_download_mission_sends_mission_requests() -> None:
    client = new_client()
    client.download(0.0)
    client.take_messages()
    client.handle_message(count(2), 0.1)
    (msg,) = client.take_messages()
    assert msg.get_type() == "MISSION_REQUEST_INT"
    assert (msg.target_system, msg.target_component, msg.seq, msg.mission_type) == (1, 1, 0, 0)
    assert client.get_timer() == pytest.approx(0.1 + ITEM_TIMEOUT_S)


def test_download_mission_resends_mission_requests_and_times_out_eventually() -> None:
    client = new_client()
    client.download(0.0)
    client.handle_message(count(2), 0.1)
    sent = client.take_messages()
    for _ in range(RETRIES):
        expire(client)
        sent += client.take_messages()
    requests = of_type(sent, "MISSION_REQUEST_INT")
    assert [m.seq for m in requests] == [0] * (RETRIES + 1)
    assert done(client) == []
    expire(client)
    assert [e.result for e in done(client)] == [MissionResult.TIMEOUT]


def test_download_mission_sends_all_mission_requests_and_ack() -> None:
    client = new_client()
    real = make_items(3)
    client.download(0.0)
    client.take_messages()
    client.handle_message(count(3), 0.1)
    assert [m.seq for m in client.take_messages()] == [0]
    client.handle_message(item_msg(real[0]), 0.2)
    assert [m.seq for m in client.take_messages()] == [1]
    client.handle_message(item_msg(real[1]), 0.3)
    assert [m.seq for m in client.take_messages()] == [2]
    client.handle_message(item_msg(real[2]), 0.4)
    (final,) = client.take_messages()
    assert (final.get_type(), final.type) == ("MISSION_ACK", mavlink.MAV_MISSION_ACCEPTED)
    assert (final.target_system, final.target_component) == (1, 1)
    (result,) = done(client)
    assert result.ok and result.items == tuple(real) and result.operation is Operation.DOWNLOAD
    assert client.known_count == 3 and not client.busy


def test_download_mission_resends_request_item_again_for_second_item() -> None:
    client = new_client()
    real = make_items(3)
    client.download(0.0)
    client.handle_message(count(3), 0.1)
    for _ in range(RETRIES - 1):  # almost exhaust the retries of the first one
        expire(client)
    client.handle_message(item_msg(real[0]), 2.0)
    sent = client.take_messages()
    assert [m.seq for m in of_type(sent, "MISSION_REQUEST_INT")] == [0] * RETRIES + [1]
    # The second item has its own retries: this time we go over the limit.
    for _ in range(RETRIES):
        expire(client)
    assert done(client) == []
    assert [m.seq for m in client.take_messages()] == [1] * RETRIES
    expire(client)
    (result,) = done(client)
    assert result.result is MissionResult.TIMEOUT and result.items == (real[0],)


def test_download_mission_doesnt_have_duplicates() -> None:
    client = new_client()
    real = make_items(3)
    client.download(0.0)
    client.handle_message(count(3), 0.1)
    client.handle_message(item_msg(real[0]), 0.2)
    for _ in range(3):  # the same item three times: just ignored
        client.handle_message(item_msg(real[1]), 0.3)
    client.handle_message(count(3), 0.35)  # a duplicated count too
    client.handle_message(item_msg(real[2]), 0.4)
    sent = client.take_messages()
    assert [m.seq for m in of_type(sent, "MISSION_REQUEST_INT")] == [0, 1, 2]
    (result,) = done(client)
    assert result.ok and result.items == tuple(real)


def test_download_mission_empty_list() -> None:
    client = new_client()
    client.download(0.0)
    client.take_messages()
    client.handle_message(count(0), 0.1)
    (final,) = client.take_messages()
    assert (final.get_type(), final.type) == ("MISSION_ACK", mavlink.MAV_MISSION_ACCEPTED)
    (result,) = done(client)
    assert result.ok and result.items == ()
    client.handle_timer(10.0)  # no timeout later
    assert client.take_messages() == [] and done(client) == []


def test_download_mission_timeout_not_triggered_during_transfer() -> None:
    client = new_client()
    real = make_items(3)
    client.download(0.0)
    client.handle_timer(TIMEOUT_S * 0.8)
    client.handle_message(count(3), TIMEOUT_S * 0.8)
    t = TIMEOUT_S * 0.8
    for item in real:
        t += ITEM_TIMEOUT_S * 0.8
        client.handle_timer(t)
        client.handle_message(item_msg(item), t)
    (result,) = done(client)
    assert result.ok and result.items == tuple(real) and result.resends == 0


def test_download_mission_can_be_cancelled() -> None:
    client = new_client()
    real = make_items(3)
    token = client.download(0.0)
    client.handle_message(count(3), 0.1)
    client.handle_message(item_msg(real[0]), 0.2)
    client.take_messages()
    assert client.cancel(0.3, token)
    (cancel,) = client.take_messages()
    assert (cancel.get_type(), cancel.type) == (
        "MISSION_ACK",
        mavlink.MAV_MISSION_OPERATION_CANCELLED,
    )
    (result,) = done(client)
    assert result.result is MissionResult.CANCELLED
    assert client.get_timer() is None


def test_download_mission_with_progress() -> None:
    client = new_client()
    real = make_items(3)
    client.download(0.0)
    client.handle_message(count(3), 0.1)
    for item in real:
        client.handle_message(item_msg(item), 0.2)
    events = client.take_events()
    progress = [(e.done, e.total) for e in events if isinstance(e, TransferProgress)]
    assert progress == [(1, 3), (2, 3), (3, 3)]


def test_download_mission_nack_ends_it() -> None:
    client = new_client()
    client.download(0.0)
    client.handle_message(ack(mavlink.MAV_MISSION_DENIED), 0.1)
    (result,) = done(client)
    assert result.result is MissionResult.DENIED and result.mav_result == mavlink.MAV_MISSION_DENIED


# -- clear and set current ------------------------------------------------------------------
def test_clear_mission_sends_clear() -> None:
    client = new_client()
    client.clear(0.0)
    (msg,) = client.take_messages()
    assert msg.get_type() == "MISSION_CLEAR_ALL"
    assert (msg.target_system, msg.target_component, msg.mission_type) == (1, 1, 0)
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.1)
    (result,) = done(client)
    assert result.ok and result.operation is Operation.CLEAR
    assert client.known_count == 0


def test_clear_mission_resends_clear_then_times_out() -> None:
    client = new_client()
    client.clear(0.0)
    sent = client.take_messages()
    for _ in range(RETRIES + 1):
        expire(client)
        sent += client.take_messages()
    assert len(of_type(sent, "MISSION_CLEAR_ALL")) == RETRIES + 1
    assert [e.result for e in done(client)] == [MissionResult.TIMEOUT]


def test_set_current_sends_set_current() -> None:
    client = new_client()
    client.set_current(2, 0.0)
    (msg,) = client.take_messages()
    assert msg.get_type() == "MISSION_SET_CURRENT"
    assert (msg.target_system, msg.target_component, msg.seq) == (1, 1, 2)
    client.handle_message(current_msg(2), 0.1)
    (result,) = done(client)
    assert result.ok and result.operation is Operation.SET_CURRENT


def test_set_current_with_retransmission_and_timeout() -> None:
    client = new_client()
    client.set_current(2, 0.0)
    sent = client.take_messages()
    for _ in range(RETRIES):
        expire(client)
        sent += client.take_messages()
    assert len(of_type(sent, "MISSION_SET_CURRENT")) == RETRIES + 1
    expire(client)
    assert [e.result for e in done(client)] == [MissionResult.TIMEOUT]


def test_set_current_with_retransmission_and_success() -> None:
    client = new_client()
    client.set_current(2, 0.0)
    for _ in range(RETRIES - 1):
        expire(client)
    client.handle_message(current_msg(1), 9.0)  # not yet: the old current item
    assert done(client) == []
    client.handle_message(current_msg(2), 9.1)
    (result,) = done(client)
    assert result.ok and result.resends == RETRIES - 1


def test_set_current_with_invalid_input() -> None:
    client = new_client()
    client.set_current(-1, 0.0)
    assert [e.result for e in done(client)] == [MissionResult.CURRENT_INVALID]
    # Beyond the mission this client last uploaded or downloaded.
    client.download(0.0)
    client.handle_message(count(0), 0.1)
    done(client)
    client.set_current(0, 0.2)
    assert [e.result for e in done(client)] == [MissionResult.CURRENT_INVALID]
    assert of_type(client.take_messages(), "MISSION_SET_CURRENT") == []


# -- the rest -------------------------------------------------------------------------------
def test_operations_are_queued_and_done_one_at_a_time() -> None:
    client = new_client()
    up = client.upload(make_items(1), 0.0)
    down = client.download(0.0)
    assert [m.get_type() for m in client.take_messages()] == ["MISSION_COUNT"]
    client.handle_message(request_int(0), 0.1)
    client.handle_message(ack(mavlink.MAV_MISSION_ACCEPTED), 0.2)
    assert [m.get_type() for m in client.take_messages()] == [
        "MISSION_ITEM_INT",
        "MISSION_REQUEST_LIST",
    ]
    assert [(e.token, e.result) for e in done(client)] == [(up, MissionResult.SUCCESS)]
    assert client.busy
    assert client.cancel(0.3, down)
    assert [(e.token, e.result) for e in done(client)] == [(down, MissionResult.CANCELLED)]


def test_a_queued_operation_can_be_cancelled_before_it_starts() -> None:
    client = new_client()
    client.upload(make_items(1), 0.0)
    queued = client.clear(0.0)
    assert client.cancel(0.1, queued)
    assert [(e.token, e.result) for e in done(client)] == [(queued, MissionResult.CANCELLED)]
    assert not client.cancel(0.1, 999)


def test_mission_current_and_item_reached_are_reported() -> None:
    client = new_client()
    client.handle_message(current_msg(4, 9), 0.0)
    client.handle_message(wire.from_vehicle(mavlink.MAVLink_mission_item_reached_message(3)), 0.1)
    stranger = Wire().carry(mavlink.MAVLink_mission_item_reached_message(7), (246, 190))
    client.handle_message(stranger, 0.2)
    assert client.take_events() == [CurrentReported(4, 9, 3), ItemReached(3)]
    assert (client.current, client.total) == (4, 9)


def test_items_keep_nan_params_through_a_download() -> None:
    client = new_client()
    real = make_items(1)
    assert math.isnan(real[0].param4)
    client.download(0.0)
    client.handle_message(count(1), 0.1)
    client.handle_message(item_msg(real[0]), 0.2)
    (result,) = done(client)
    assert result.items == tuple(real)
