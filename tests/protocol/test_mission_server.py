"""Mission server (vehicle side), as a spec: the rules of the mission protocol.

Pure: messages go in through real MAVLink 2 frames (``Wire``), time is injected.
"""

from __future__ import annotations

import math

import pytest
from test_mission_harness import GCS_ID, OTHER_GCS_ID, Wire, make_items, of_type

from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.mission_items import MissionItem
from protocol.mission_server import (
    CurrentChanged,
    MissionCleared,
    MissionReplaced,
    MissionServer,
    UploadFailed,
)

wire = Wire()
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
WARNING = mavlink.MAV_SEVERITY_WARNING


def new_server(**kw: object) -> MissionServer:
    return MissionServer(1, 1, current_interval_s=None, **kw)  # type: ignore[arg-type]


def gcs(msg: MAVLinkMessage, other: bool = False) -> MAVLinkMessage:
    return wire.from_other_gcs(msg) if other else wire.from_gcs(msg)


def count(n: int, mission_type: int = 0, other: bool = False) -> MAVLinkMessage:
    return gcs(mavlink.MAVLink_mission_count_message(1, 1, n, mission_type), other)


def item(it: MissionItem, other: bool = False) -> MAVLinkMessage:
    return gcs(it.to_message(1, 1), other)


def request_int(seq: int, mission_type: int = 0, other: bool = False) -> MAVLinkMessage:
    return gcs(mavlink.MAVLink_mission_request_int_message(1, 1, seq, mission_type), other)


def request_list(mission_type: int = 0, other: bool = False) -> MAVLinkMessage:
    return gcs(mavlink.MAVLink_mission_request_list_message(1, 1, mission_type), other)


def clear_all(mission_type: int = 0, other: bool = False) -> MAVLinkMessage:
    return gcs(mavlink.MAVLink_mission_clear_all_message(1, 1, mission_type), other)


def gcs_ack(code: int) -> MAVLinkMessage:
    return gcs(mavlink.MAVLink_mission_ack_message(1, 1, code, 0))


def acks(msgs: list[MAVLinkMessage]) -> list[int]:
    return [m.type for m in of_type(msgs, "MISSION_ACK")]


def requests(msgs: list[MAVLinkMessage]) -> list[int]:
    return [m.seq for m in of_type(msgs, "MISSION_REQUEST_INT")]


def upload(server: MissionServer, items: list[MissionItem], t: float = 0.0) -> list[MAVLinkMessage]:
    """A clean upload; returns what the server sent."""
    server.handle_message(count(len(items)), t)
    for it in items:
        server.handle_message(item(it), t)
    return server.take_messages()


def with_mission(n: int = 3) -> MissionServer:
    server = new_server()
    upload(server, make_items(n))
    server.take_events()
    return server


# -- upload ----------------------------------------------------------------------------------
def test_upload_requests_each_item_in_turn_then_acks_and_replaces_the_mission() -> None:
    server = new_server()
    items = make_items(3)
    server.handle_message(count(3), 0.0)
    (req,) = server.take_messages()
    assert (req.get_type(), req.seq, req.mission_type) == ("MISSION_REQUEST_INT", 0, 0)
    assert (req.target_system, req.target_component) == GCS_ID
    assert server.uploading and server.items == ()
    server.handle_message(item(items[0]), 0.1)
    server.handle_message(item(items[1]), 0.2)
    assert requests(server.take_messages()) == [1, 2]
    assert server.items == ()  # nothing stored before the last item
    server.handle_message(item(items[2]), 0.3)
    sent = server.take_messages()
    (ack,) = of_type(sent, "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_ACCEPTED, 0)
    assert (ack.target_system, ack.target_component) == GCS_ID
    assert server.items == tuple(items) and not server.uploading
    assert server.take_events() == [MissionReplaced(tuple(items), 0)]
    (current,) = of_type(sent, "MISSION_CURRENT")
    assert (current.seq, current.total) == (0, 3)


def serve_timers_until(server: MissionServer, end_s: float) -> list[MAVLinkMessage]:
    """Serve every timer the server asks for before ``end_s``; what it sent meanwhile."""
    sent: list[MAVLinkMessage] = []
    while (t := server.get_timer()) is not None and t < end_s:
        server.handle_timer(t)
        sent += server.take_messages()
    return sent


def test_upload_resends_request_on_timeout_then_gives_up_keeping_the_old_mission() -> None:
    server = with_mission(2)
    old = server.items
    server.handle_message(count(5), 0.0)
    server.handle_message(item(make_items(5)[0]), 0.0)
    sent = server.take_messages()
    assert requests(sent) == [0, 1]
    # Silent GCS: item 1 is asked for again every item_timeout_s, for upload_timeout_s.
    sent = serve_timers_until(server, server.upload_timeout_s - 1e-9)
    resends = round(server.upload_timeout_s / server.item_timeout_s) - 1
    assert requests(sent) == [1] * resends and acks(sent) == []
    assert server.uploading
    sent = serve_timers_until(server, server.upload_timeout_s + server.item_timeout_s)
    assert acks(sent) == [mavlink.MAV_MISSION_OPERATION_CANCELLED]
    assert server.items == old and not server.uploading
    (failed,) = server.take_events()
    assert isinstance(failed, UploadFailed) and (failed.received, failed.count) == (1, 5)
    assert server.get_timer() is None


def test_an_upload_whose_every_item_comes_two_seconds_late_completes() -> None:
    # A station on a busy machine answered requests a second or two late, after the
    # vehicle had asked again and again: a budget of five re-sends (1.25 s) cancelled
    # its uploads, though every item came.
    server = new_server()
    items = make_items(3)
    server.handle_message(count(3), 0.0)
    for seq, it in enumerate(items):
        answered_s = (seq + 1) * 2.0
        serve_timers_until(server, answered_s)
        server.handle_message(item(it), answered_s)
    assert acks(server.take_messages()) == [mavlink.MAV_MISSION_ACCEPTED]
    assert server.items == tuple(items)
    assert server.stats["requests_resent"] == 3 * 7  # every 0.25 s while it waited


def test_a_gcs_sending_stale_copies_of_an_item_keeps_its_upload_open() -> None:
    # Copies of an item already held are late answers to earlier requests: the GCS is
    # there, only slow, so the upload is not given up while they come.
    server = new_server()
    items = make_items(2)
    server.handle_message(count(2), 0.0)
    server.handle_message(item(items[0]), 0.1)
    for k in range(1, 4):
        serve_timers_until(server, k * 4.0)
        server.handle_message(item(items[0]), k * 4.0)
    assert server.uploading
    server.handle_message(item(items[1]), 12.5)
    assert acks(server.take_messages()) == [mavlink.MAV_MISSION_ACCEPTED]
    assert server.items == tuple(items)


def test_over_a_link_slower_than_the_item_timeout_requests_wait_for_the_round_trip() -> None:
    # With a 0.4 s round trip each request went out again at 0.25 s, drew a second copy
    # of the item, and both ends spent their retries on copies (1 % of 2-item uploads
    # failed over 200 ms each way at 20 % loss; 0.2 % now).
    server = new_server()
    items = make_items(2)
    server.handle_message(count(2), 0.0)
    server.handle_message(item(items[0]), 0.4)
    server.handle_message(item(items[1]), 0.8)
    assert acks(server.take_messages()) == [mavlink.MAV_MISSION_ACCEPTED]
    server.handle_message(count(2), 2.0)
    wait_s = server.get_timer() - 2.0  # type: ignore[operator]
    assert 0.4 < wait_s <= 6 * server.item_timeout_s
    # A new server, before any round trip, waits the protocol's 250 ms.
    fresh = new_server()
    fresh.handle_message(count(2), 2.0)
    assert fresh.get_timer() == pytest.approx(2.0 + fresh.item_timeout_s)


def test_upload_is_atomic_a_rejected_item_keeps_the_old_mission() -> None:
    server = with_mission(2)
    old = server.items
    bad = make_items(3)
    bad[1] = MissionItem.waypoint(1, 95.0, 0.0, 100.0)  # latitude out of range
    sent = upload(server, bad)
    assert acks(sent) == [mavlink.MAV_MISSION_INVALID_PARAM5_X]
    assert requests(sent) == [0, 1]  # item 2 never requested
    assert server.items == old and not server.uploading
    assert [type(e) for e in server.take_events()] == [UploadFailed]


def test_upload_is_atomic_a_cancelled_upload_keeps_the_old_mission() -> None:
    server = with_mission(2)
    old = server.items
    server.handle_message(count(3), 0.0)
    server.handle_message(item(make_items(3)[0]), 0.1)
    server.take_messages()
    server.handle_message(gcs_ack(mavlink.MAV_MISSION_OPERATION_CANCELLED), 0.2)
    assert server.take_messages() == []
    assert server.items == old and not server.uploading and server.get_timer() is None
    (failed,) = server.take_events()
    assert failed.result == mavlink.MAV_MISSION_OPERATION_CANCELLED


def test_upload_out_of_order_item_is_dropped_and_the_expected_one_requested_again() -> None:
    server = new_server()
    items = make_items(3)
    server.handle_message(count(3), 0.0)
    server.handle_message(item(items[0]), 0.1)
    server.handle_message(item(items[2]), 0.2)  # item 1 got lost
    assert requests(server.take_messages()) == [0, 1, 1]
    server.handle_message(item(items[1]), 0.3)
    server.handle_message(item(items[2]), 0.4)
    assert acks(server.take_messages()) == [mavlink.MAV_MISSION_ACCEPTED]
    assert server.items == tuple(items)


def test_upload_duplicate_items_and_counts_are_tolerated() -> None:
    server = new_server()
    items = make_items(3)
    server.handle_message(count(3), 0.0)
    server.handle_message(count(3), 0.0)  # re-sent before any item: ask again for 0
    server.handle_message(item(items[0]), 0.1)
    server.handle_message(item(items[0]), 0.1)  # duplicate: dropped
    server.handle_message(item(items[1]), 0.2)
    server.handle_message(item(items[1]), 0.2)
    server.handle_message(item(items[2]), 0.3)
    sent = server.take_messages()
    assert requests(sent) == [0, 0, 1, 2]
    assert acks(sent) == [mavlink.MAV_MISSION_ACCEPTED]
    assert server.items == tuple(items)


def test_a_new_count_of_the_same_length_mid_upload_restarts_at_item_0_never_mixing_plans() -> None:
    server = new_server()
    old_plan = make_items(3)
    new_plan = [it.with_seq(i, current=i == 0) for i, it in enumerate(make_items(6)[3:])]
    server.handle_message(count(3), 0.0)
    server.handle_message(item(old_plan[0]), 0.1)
    server.handle_message(item(old_plan[1]), 0.2)
    server.take_messages()
    sent = upload(server, new_plan, 0.3)  # the station restarts with another plan
    assert requests(sent) == [0, 1, 2]
    assert acks(sent) == [mavlink.MAV_MISSION_ACCEPTED]
    assert server.items == tuple(new_plan)


def test_upload_lost_final_ack_is_sent_again_when_the_last_item_comes_again() -> None:
    server = new_server()
    items = make_items(2)
    upload(server, items)
    server.handle_message(item(items[1]), 2.0)  # the GCS never saw our ACK
    assert acks(server.take_messages()) == [mavlink.MAV_MISSION_ACCEPTED]
    server.handle_message(item(items[0]), 2.1)  # anything else from before: ignored
    assert server.take_messages() == []
    assert [type(e) for e in server.take_events()] == [MissionReplaced]


def test_upload_restarts_when_the_same_gcs_sends_a_new_count() -> None:
    server = new_server()
    server.handle_message(count(5), 0.0)
    server.handle_message(item(make_items(5)[0]), 0.1)
    items = make_items(2)
    sent = upload(server, items, 0.2)
    assert requests(sent) == [0, 1, 0, 1]
    assert server.items == tuple(items)


def test_upload_from_a_second_gcs_during_an_upload_is_denied() -> None:
    server = with_mission(1)
    old = server.items
    items = make_items(2)
    server.handle_message(count(2), 0.0)
    server.handle_message(item(items[0]), 0.1)
    server.take_messages()
    for msg in (count(4, other=True), item(items[1], other=True), clear_all(other=True)):
        server.handle_message(msg, 0.2)
        (nack,) = of_type(server.take_messages(), "MISSION_ACK")
        assert nack.type == mavlink.MAV_MISSION_DENIED
        assert (nack.target_system, nack.target_component) == OTHER_GCS_ID
    for msg in (request_list(other=True), request_int(0, other=True)):
        server.handle_message(msg, 0.2)
        assert acks(server.take_messages()) == [mavlink.MAV_MISSION_DENIED]
    assert server.items == old
    # The first GCS finishes undisturbed.
    server.handle_message(item(items[1]), 0.3)
    assert acks(server.take_messages()) == [mavlink.MAV_MISSION_ACCEPTED]
    assert server.items == tuple(items)


def test_an_upload_no_item_of_which_came_gives_way_to_another_gcs() -> None:
    # A spoofed sender that opens uploads and never sends an item must not lock out
    # the real station (the server holds one transfer at a time).
    server = with_mission(1)
    old = server.items
    server.handle_message(count(5, other=True), 0.0)
    server.take_messages()
    items = make_items(2)
    sent = upload(server, items, 0.1)
    assert acks(sent) == [mavlink.MAV_MISSION_ACCEPTED]
    assert server.items == tuple(items) != old
    # The opener's late item is refused, and changes nothing.
    server.handle_message(item(make_items(5)[0], other=True), 0.2)
    assert server.items == tuple(items)


@pytest.mark.parametrize("field", ["z", "param1", "param2", "x"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_an_item_with_a_non_finite_position_or_parameter_is_rejected_and_counted(
    field: str, value: float
) -> None:
    server = with_mission(2)
    old = server.items
    bad = make_items(2)[1].to_message(1, 1)
    if field == "x":
        # A legacy float item: its latitude in degrees.
        bad = gcs(
            mavlink.MAVLink_mission_item_message(
                1, 1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_NAV_WAYPOINT,
                0, 1, 0, 0, 0, 0, value, -4.2882, 100.0, 0,
            )
        )  # fmt: skip
    else:
        setattr(bad, field, value)
        bad = gcs(bad)
    server.handle_message(count(2), 0.0)
    server.handle_message(item(make_items(2)[0]), 0.1)
    server.take_messages()
    server.handle_message(bad, 0.2)
    (ack,) = of_type(server.take_messages(), "MISSION_ACK")
    assert ack.type != mavlink.MAV_MISSION_ACCEPTED
    assert server.items == old
    assert server.stats["items_rejected"] == 1


def test_a_download_or_clear_by_the_uploading_gcs_ends_its_upload() -> None:
    server = with_mission(2)
    old = server.items
    server.handle_message(count(4), 0.0)
    server.take_messages()
    server.handle_message(request_list(), 0.1)  # the GCS moved on
    (reply,) = server.take_messages()
    assert (reply.get_type(), reply.count) == ("MISSION_COUNT", 2)
    assert not server.uploading and server.items == old


def texts(msgs: list[MAVLinkMessage]) -> list[tuple[int, str]]:
    return [(msg.severity, msg.text) for msg in of_type(msgs, "STATUSTEXT")]


def test_every_refused_upload_is_also_told_the_operator_in_a_warning_naming_the_result() -> None:
    server = new_server(capacity=10)
    server.handle_message(count(11), 0.0)
    assert texts(server.take_messages()) == [(WARNING, "Mission refused: NO_SPACE")]
    bad = make_items(3)
    bad[1] = MissionItem.waypoint(1, 95.0, 0.0, 100.0)  # latitude out of range
    assert texts(upload(server, bad)) == [(WARNING, "Mission refused: INVALID_PARAM5_X at item 1")]
    server.handle_message(count(2), 1.0)
    server.handle_message(item(make_items(2)[0]), 1.0)
    server.handle_message(count(4, other=True), 1.1)
    assert texts(server.take_messages()) == [(WARNING, "Mission refused: DENIED")]
    while (deadline := server.get_timer()) is not None:
        server.handle_timer(deadline)
    assert texts(server.take_messages()) == [
        (WARNING, "Mission refused: OPERATION_CANCELLED at item 1")
    ]
    # An accepted upload, a GCS cancelling its own, a download: no text.
    assert texts(upload(server, make_items(2))) == []
    server.handle_message(count(2), 2.0)
    server.handle_message(gcs_ack(mavlink.MAV_MISSION_OPERATION_CANCELLED), 2.1)
    server.handle_message(request_list(), 2.2)
    server.handle_message(request_int(7), 2.3)
    assert texts(server.take_messages()) == []


def test_upload_of_too_many_items_gets_no_space() -> None:
    server = new_server(capacity=10)
    server.handle_message(count(11), 0.0)
    assert acks(server.take_messages()) == [mavlink.MAV_MISSION_NO_SPACE]
    assert not server.uploading
    server.handle_message(count(10), 0.1)
    assert requests(server.take_messages()) == [0]


@pytest.mark.parametrize("mission_type", [FENCE, RALLY])
def test_unsupported_mission_types_get_unsupported(mission_type: int) -> None:
    server = with_mission(2)
    for msg in (
        count(3, mission_type),
        request_list(mission_type),
        request_int(0, mission_type),
        clear_all(mission_type),
    ):
        server.handle_message(msg, 0.0)
        (nack,) = server.take_messages()
        assert (nack.get_type(), nack.type) == ("MISSION_ACK", mavlink.MAV_MISSION_UNSUPPORTED)
        assert nack.mission_type == mission_type
    assert len(server.items) == 2 and not server.uploading


WP = MissionItem.waypoint
BAD_ITEMS = [
    pytest.param(
        MissionItem(0, command=mavlink.MAV_CMD_NAV_LAND, x=558721000, y=-42882000),
        mavlink.MAV_MISSION_UNSUPPORTED,
        id="unknown command",
    ),
    pytest.param(
        MissionItem(0, frame=mavlink.MAV_FRAME_LOCAL_NED),
        mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
        id="local frame",
    ),
    pytest.param(
        MissionItem(0, frame=mavlink.MAV_FRAME_MISSION),
        mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
        id="mission frame",
    ),
    pytest.param(WP(0, 90.5, 0.0, 100.0), mavlink.MAV_MISSION_INVALID_PARAM5_X, id="lat > 90"),
    pytest.param(WP(0, -91.0, 0.0, 100.0), mavlink.MAV_MISSION_INVALID_PARAM5_X, id="lat < -90"),
    pytest.param(WP(0, 55.0, 180.5, 100.0), mavlink.MAV_MISSION_INVALID_PARAM6_Y, id="lon > 180"),
    pytest.param(
        WP(0, 55.0, -4.0, 100.0, hold_s=math.nan),
        mavlink.MAV_MISSION_INVALID_PARAM1,
        id="hold time NaN",
    ),
    pytest.param(
        WP(0, 55.0, -4.0, 100.0, acceptance_radius_m=-1.0),
        mavlink.MAV_MISSION_INVALID_PARAM2,
        id="negative acceptance radius",
    ),
    pytest.param(
        MissionItem(0, param3=math.inf, x=1, y=1),
        mavlink.MAV_MISSION_INVALID_PARAM3,
        id="infinite pass radius",
    ),
    pytest.param(
        MissionItem(0, param4=-math.inf, x=1, y=1),
        mavlink.MAV_MISSION_INVALID_PARAM4,
        id="infinite yaw",
    ),
    pytest.param(WP(0, 55.0, -4.0, math.nan), mavlink.MAV_MISSION_INVALID_PARAM7, id="alt NaN"),
]


@pytest.mark.parametrize(("bad", "code"), BAD_ITEMS)
def test_items_the_vehicle_cannot_fly_get_the_matching_result(bad: MissionItem, code: int) -> None:
    server = with_mission(1)
    old = server.items
    sent = upload(server, [bad.with_seq(0, current=True)])
    assert acks(sent) == [code]
    assert server.items == old


GLOBAL_FRAMES = [
    mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL,
]


@pytest.mark.parametrize("frame", GLOBAL_FRAMES)
def test_waypoints_in_other_global_frames_are_accepted_as_dege7(frame: int) -> None:
    # MAVProxy sends file waypoints (frame 3, or 0 for home) as MISSION_ITEM_INT with degE7.
    server = new_server()
    wp = MissionItem.waypoint(0, 55.8721, -4.2882, 50.0, frame=frame, current=True)
    assert acks(upload(server, [wp])) == [mavlink.MAV_MISSION_ACCEPTED]
    assert server.items == (wp,)


def test_upload_with_two_current_items_takes_the_first_as_current() -> None:
    server = new_server()
    items = make_items(3, current=1)
    items[2] = items[2].with_seq(2, current=True)
    upload(server, items)
    assert server.current == 1
    assert server.take_events() == [MissionReplaced(tuple(items), 1)]


def test_mission_count_zero_clears() -> None:
    server = with_mission(3)
    server.handle_message(count(0), 1.0)
    sent = server.take_messages()
    assert acks(sent) == [mavlink.MAV_MISSION_ACCEPTED]
    assert requests(sent) == []
    assert server.items == () and server.take_events() == [MissionCleared()]
    (current,) = of_type(sent, "MISSION_CURRENT")
    assert (current.total, current.mission_state) == (0xFFFF, mavlink.MISSION_STATE_NO_MISSION)


def test_legacy_mission_item_upload_converts_degrees_to_dege7() -> None:
    server = new_server()
    server.handle_message(count(1), 0.0)
    legacy = mavlink.MAVLink_mission_item_message(
        1, 1, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_NAV_WAYPOINT,
        1, 1, 0.0, 200.0, 0.0, math.nan, 55.8721, -4.2882, 120.0, 0,
    )  # fmt: skip
    server.handle_message(gcs(legacy), 0.1)
    assert acks(server.take_messages()) == [mavlink.MAV_MISSION_ACCEPTED]
    (stored,) = server.items
    assert stored.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    # float32 degrees on the wire: ~1e-6 deg, about 0.1 m
    assert abs(stored.x - 558721000) < 20 and abs(stored.y - (-42882000)) < 20
    assert stored.z == 120.0 and stored.param2 == 200.0


# -- download --------------------------------------------------------------------------------
def test_download_answers_the_count_then_each_item_flagged_current() -> None:
    server = with_mission(3)
    server.set_current(1)
    server.take_messages()
    server.handle_message(request_list(), 0.0)
    (reply,) = server.take_messages()
    assert (reply.get_type(), reply.count, reply.mission_type) == ("MISSION_COUNT", 3, 0)
    assert (reply.target_system, reply.target_component) == GCS_ID
    got = []
    for seq in range(3):
        server.handle_message(request_int(seq), 0.1)
        (msg,) = server.take_messages()
        assert msg.get_type() == "MISSION_ITEM_INT"
        assert (msg.target_system, msg.target_component) == GCS_ID
        got.append(MissionItem.from_message(msg))
    assert [it.current for it in got] == [0, 1, 0]
    assert [it.with_seq(it.seq, current=False) for it in got] == [
        it.with_seq(it.seq, current=False) for it in server.items
    ]
    server.handle_message(gcs_ack(mavlink.MAV_MISSION_ACCEPTED), 0.2)
    assert server.take_messages() == [] and server.take_events() == []


def test_legacy_mission_request_is_answered_with_mission_item_int() -> None:
    server = with_mission(2)
    server.handle_message(gcs(mavlink.MAVLink_mission_request_message(1, 1, 1, 0)), 0.0)
    (msg,) = server.take_messages()
    assert msg.get_type() == "MISSION_ITEM_INT"
    assert MissionItem.from_message(msg) == server.items[1]


def test_download_request_out_of_range_gets_invalid_sequence() -> None:
    server = with_mission(2)
    server.handle_message(request_int(2), 0.0)
    assert acks(server.take_messages()) == [mavlink.MAV_MISSION_INVALID_SEQUENCE]


def test_download_of_an_empty_mission_is_a_count_of_zero() -> None:
    server = new_server()
    server.handle_message(request_list(), 0.0)
    (reply,) = server.take_messages()
    assert (reply.get_type(), reply.count) == ("MISSION_COUNT", 0)


# -- clear, current, reached -------------------------------------------------------------------
@pytest.mark.parametrize("mission_type", [0, mavlink.MAV_MISSION_TYPE_ALL])
def test_clear_all_clears_and_acks(mission_type: int) -> None:
    server = with_mission(3)
    server.handle_message(clear_all(mission_type), 0.0)
    (ack,) = of_type(server.take_messages(), "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_ACCEPTED, mission_type)
    assert server.items == () and server.take_events() == [MissionCleared()]


def test_set_current_broadcasts_mission_current_and_tells_the_vehicle() -> None:
    server = with_mission(3)
    server.take_messages()
    server.handle_message(gcs(mavlink.MAVLink_mission_set_current_message(1, 1, 2)), 0.0)
    (current,) = server.take_messages()
    assert (current.get_type(), current.seq, current.total) == ("MISSION_CURRENT", 2, 3)
    assert server.current == 2 and server.take_events() == [CurrentChanged(2)]


def test_set_current_with_a_bad_seq_is_an_error_and_changes_nothing() -> None:
    server = with_mission(3)
    server.handle_message(gcs(mavlink.MAVLink_mission_set_current_message(1, 1, 3)), 0.0)
    (text,) = server.take_messages()
    assert text.get_type() == "STATUSTEXT" and text.severity == mavlink.MAV_SEVERITY_WARNING
    assert "3" in text.text
    assert server.current == 0 and server.take_events() == []


def test_do_set_mission_current_hook_for_the_command_server() -> None:
    server = with_mission(3)
    server.take_messages()
    assert server.do_set_mission_current(1, 5.0) is True
    assert [m.seq for m in of_type(server.take_messages(), "MISSION_CURRENT")] == [1]
    assert server.take_events() == [CurrentChanged(1)]
    assert server.do_set_mission_current(7, 5.0) is False
    assert server.current == 1


def test_the_vehicle_reports_its_progress() -> None:
    server = with_mission(3)
    server.take_messages()
    assert server.set_current(1)
    server.item_reached(0)
    assert not server.set_current(3)
    server.set_mission_state(mavlink.MISSION_STATE_ACTIVE)
    sent = server.take_messages()
    assert [m.get_type() for m in sent] == [
        "MISSION_CURRENT",
        "MISSION_ITEM_REACHED",
        "MISSION_CURRENT",
    ]
    assert (sent[0].seq, sent[1].seq, sent[2].mission_state) == (1, 0, mavlink.MISSION_STATE_ACTIVE)
    assert server.take_events() == []  # the vehicle's own moves are not echoed back


def test_mission_current_is_broadcast_periodically() -> None:
    server = MissionServer(1, 1, current_interval_s=1.0)
    assert server.get_timer() == 0.0
    server.handle_timer(0.0)
    server.handle_timer(0.5)
    server.handle_timer(1.0)
    sent = server.take_messages()
    assert [m.get_type() for m in sent] == ["MISSION_CURRENT"] * 2
    assert server.get_timer() == 2.0


def test_messages_for_other_systems_or_components_are_ignored() -> None:
    server = with_mission(2)
    server.take_messages()
    for msg in (
        gcs(mavlink.MAVLink_mission_clear_all_message(2, 1, 0)),
        gcs(mavlink.MAVLink_mission_count_message(1, 154, 0, 0)),
        gcs(mavlink.MAVLink_mission_request_list_message(3, 0, 0)),
    ):
        server.handle_message(msg, 0.0)
    assert server.take_messages() == [] and len(server.items) == 2
    server.handle_message(gcs(mavlink.MAVLink_mission_request_list_message(0, 0, 0)), 0.0)
    assert [m.count for m in server.take_messages()] == [2]  # target 0: everyone


def test_load_stores_a_mission_without_a_transfer() -> None:
    server = new_server(capacity=2)
    items = make_items(2)
    assert server.load(items, current=1) == mavlink.MAV_MISSION_ACCEPTED
    assert server.items == tuple(items) and server.current == 1
    assert server.load(make_items(3)) == mavlink.MAV_MISSION_NO_SPACE
    assert server.load([items[1]]) == mavlink.MAV_MISSION_INVALID_SEQUENCE
    assert server.items == tuple(items)
