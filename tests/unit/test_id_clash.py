"""Two vehicles answering as one system id are noticed; one vehicle on many links never is."""

from __future__ import annotations

import math
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.id_clash import (
    EVIDENCE_WINDOW_S,
    UID_POLL_S,
    ClashDetector,
    SystemIdClash,
    SystemIdClashEnded,
)
from gcs.station import GroundStation
from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.mission_file import MissionPlan, load_plan
from tests.fleet_process import write_mission

m = mavlink
A, B, C = ("127.0.0.1", 14601), ("127.0.0.1", 15601), ("127.0.0.1", 14551)
#: The Puma's top speed, m/s (273 km/h).
PUMA_TOP_SPEED_MPS = 75.0


def clashes(events: list[SystemIdClash | SystemIdClashEnded]) -> list[SystemIdClash]:
    return [e for e in events if isinstance(e, SystemIdClash)]


@st.composite
def one_vehicle_heard_on_links(draw: st.DrawFn) -> list[tuple[float, str, tuple[object, ...]]]:
    """Receptions of one vehicle (any course at up to its top speed, one uid) over 1 to 3
    addresses, each delayed by any jitter up to 5 s: (arrival s, kind, fields) in order."""
    n_links = draw(st.integers(1, 3))
    links = [("127.0.0.1", 14601 + 1000 * i) for i in range(n_links)]
    uid = draw(st.integers(0, 2**64 - 1))
    north_m = east_m = 0.0
    heading = draw(st.floats(0, 2 * math.pi))
    speed_mps = draw(st.floats(0, PUMA_TOP_SPEED_MPS))
    boot_offset_s = draw(st.floats(0, 1000))
    receptions: list[tuple[float, str, tuple[object, ...]]] = []
    for second in range(draw(st.integers(2, 40))):
        if draw(st.booleans()):
            heading = draw(st.floats(0, 2 * math.pi))
            speed_mps = draw(st.floats(0, PUMA_TOP_SPEED_MPS))
        north_m += speed_mps * math.cos(heading)
        east_m += speed_mps * math.sin(heading)
        time_boot_s = round(boot_offset_s + second, 3)  # whole milliseconds on the wire
        for link in draw(st.lists(st.sampled_from(links), min_size=1, unique=True)):
            arrival_s = second + draw(st.floats(0, 5))
            receptions.append((arrival_s, "position", (link, time_boot_s, north_m, east_m)))
            if draw(st.integers(0, 9)) == 0:
                receptions.append((arrival_s, "uid", (link, uid)))
    return sorted(receptions, key=lambda r: r[0])


@settings(max_examples=200, deadline=None)
@given(one_vehicle_heard_on_links())
def test_one_vehicle_on_any_links_with_any_jitter_never_clashes(
    receptions: list[tuple[float, str, tuple[object, ...]]],
) -> None:
    detector = ClashDetector()
    events = []
    for arrival_s, kind, fields in receptions:
        if kind == "position":
            link, time_boot_s, north_m, east_m = fields
            detector.position(1, link, time_boot_s, north_m, east_m, arrival_s)  # type: ignore[arg-type]
        else:
            link, uid = fields
            detector.uid(1, link, uid, arrival_s)  # type: ignore[arg-type]
        events += detector.update(arrival_s)
    assert events == []
    assert not detector.clashing(1)


@settings(max_examples=100, deadline=None)
@given(
    offset_s=st.floats(0, 5),
    extra_m=st.floats(10, 5000),
    bearing=st.floats(0, 2 * math.pi),
    first=st.floats(0, 0.99),
)
def test_two_vehicles_apart_clash_within_10_s_from_their_positions_alone(
    offset_s: float, extra_m: float, bearing: float, first: float
) -> None:
    # Two vehicles flying side by side, further apart than a Puma flies in the gap between
    # their clocks (booted offset_s apart) and their reports, one address (a router).
    apart_m = 100.0 * (offset_s + 1.0) + 50.0 + 42.0 + extra_m
    detector = ClashDetector()
    found = []
    now_s = 100.0
    while now_s < 110.0 and not found:
        for vehicle, clock_s in ((0, now_s), (1, now_s - offset_s)):
            flown_m = 42.0 * now_s
            north_m = flown_m + vehicle * apart_m * math.cos(bearing)
            east_m = vehicle * apart_m * math.sin(bearing)
            detector.position(1, A, clock_s, north_m, east_m, now_s + first + 0.5 * vehicle)
        found = clashes(detector.update(now_s + 1.0))
        now_s += 1.0
    assert [e.system_id for e in found] == [1]
    assert "jumps" in found[0].evidence[0]


def test_two_uids_for_one_system_are_a_clash_at_once_naming_both_addresses() -> None:
    detector = ClashDetector()
    detector.heard(1, A, 10.0)
    detector.uid(1, A, 0x1A01, 10.2)
    detector.uid(1, B, 0x2B01, 10.3)
    detector.uid(2, C, 0x1A02, 10.3)
    (event,) = detector.update(10.4)
    assert event == SystemIdClash(
        1, 10.4, ("uids 0x1a01, 0x2b01",), ("127.0.0.1:14601", "127.0.0.1:15601")
    )
    assert detector.clashing(1) and not detector.clashing(2)


def test_a_clash_lasts_while_both_answer_and_ends_10_s_after_one_went_away() -> None:
    detector = ClashDetector()
    now_s = 0.0
    raised = []
    for _ in range(10):  # both answer every poll for 20 s
        detector.uid(1, A, 1, now_s)
        detector.uid(1, B, 2, now_s)
        raised += detector.update(now_s)
        now_s += UID_POLL_S
    assert [type(e) for e in raised] == [SystemIdClash]
    assert detector.clashing(1)
    gone_s = now_s - UID_POLL_S  # the last answer of uid 2
    while now_s < gone_s + EVIDENCE_WINDOW_S:
        detector.uid(1, A, 1, now_s)
        assert detector.update(now_s) == []
        now_s += 0.5
    detector.uid(1, A, 1, now_s)
    assert detector.update(now_s + 0.01) == [SystemIdClashEnded(1, now_s + 0.01, EVIDENCE_WINDOW_S)]
    assert not detector.clashing(1)


def test_one_jump_is_a_reset_not_a_clash() -> None:
    # A vehicle rebooted back at its entry point: its position jumps once.
    detector = ClashDetector()
    detector.position(1, A, 500.0, 3000.0, 3000.0, 10.0)
    detector.position(1, A, 0.5, -300.0, -300.0, 11.0)
    for k in range(1, 20):
        detector.position(1, A, 0.5 + k, -300.0 + 42.0 * k, -300.0, 11.0 + k)
        assert detector.update(11.0 + k) == []


def test_the_uid_is_asked_once_per_new_address_and_every_2_s_while_a_clash_lasts() -> None:
    detector = ClashDetector()
    detector.heard(1, A, 0.0)
    detector.heard(2, C, 0.0)
    assert detector.uid_questions(0.0) == [1, 2]
    detector.heard(1, A, 0.5)
    assert detector.uid_questions(0.5) == []
    detector.heard(1, B, 1.0)
    assert detector.uid_questions(1.0) == [1]
    detector.uid(1, A, 1, 1.1)
    detector.uid(1, B, 2, 1.1)
    detector.update(1.2)
    assert detector.uid_questions(2.0) == []
    assert detector.uid_questions(3.0) == [1]
    assert detector.uid_questions(4.0) == []


# -- the station --------------------------------------------------------------------------
def plan(folder: Path) -> MissionPlan:
    return load_plan(write_mission(folder))


def frame(msg: MAVLinkMessage, sysid: int, compid: int) -> bytes:
    return Codec(sysid, compid).encode(msg)


def heartbeat(kind: int = m.MAV_TYPE_HELICOPTER) -> MAVLinkMessage:
    return m.MAVLink_heartbeat_message(kind, m.MAV_AUTOPILOT_GENERIC, 0, 0, 4, 3)


def autopilot_version(uid: int) -> MAVLinkMessage:
    z = [0] * 8
    return m.MAVLink_autopilot_version_message(0, 0, 0, 0, 0, z, z, z, 0, 0, uid, [0] * 18)


def requests_for_uid(out: list[tuple[bytes, object]]) -> list[object]:
    codec = Codec(1, 1)
    return [
        addr
        for data, addr in out
        for msg in codec.decode_datagram(data)
        if msg.get_type() == "COMMAND_LONG" and msg.command == m.MAV_CMD_REQUEST_MESSAGE
        and msg.param1 == m.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    ]  # fmt: skip


def test_a_companion_computer_and_a_second_gcs_on_other_ports_are_no_clash(
    tmp_path: Path,
) -> None:
    # The companion (1, 191) has its own port and even its own AUTOPILOT_VERSION; a
    # second GCS on system 255 another: neither is a second vehicle 1.
    station = GroundStation(plan(tmp_path))
    for second in range(15):
        now_s = float(second)
        station.receive_datagram(frame(heartbeat(), 1, 1), A, now_s)
        station.receive_datagram(frame(heartbeat(m.MAV_TYPE_ONBOARD_CONTROLLER), 1, 191), B, now_s)
        station.receive_datagram(frame(heartbeat(m.MAV_TYPE_GCS), 255, 190), C, now_s)
        station.receive_datagram(frame(autopilot_version(0x1A01), 1, 1), A, now_s)
        station.receive_datagram(frame(autopilot_version(0x77), 1, 191), B, now_s)
        station.handle_timer(now_s)
        station.datagrams_to_send(now_s)
    assert station.id_clashes == [] and station.clash_warnings() == []


def test_the_station_asks_a_new_address_for_the_uid_and_warns_of_two_uids(
    tmp_path: Path,
) -> None:
    station = GroundStation(plan(tmp_path))
    station.receive_datagram(frame(heartbeat(), 1, 1), A, 0.0)
    station.handle_timer(0.0)
    assert requests_for_uid(station.datagrams_to_send(0.0)) == [A]
    station.receive_datagram(frame(autopilot_version(0x1A01), 1, 1), A, 0.1)
    station.receive_datagram(frame(heartbeat(), 1, 1), B, 0.5)
    station.handle_timer(0.5)
    station.handle_timer(1.0)
    assert set(requests_for_uid(station.datagrams_to_send(1.0))) == {A, B}
    station.receive_datagram(frame(autopilot_version(0x2B01), 1, 1), B, 1.1)
    station.handle_timer(1.2)
    assert station.clash_warnings() == [
        "WARNING system id 1 clash: uids 0x1a01, 0x2b01 (not dispatched)"
    ]
    assert "WARNING system id 1 clash" in station.status_line()
    (record,) = station.report(1.0)["id_clashes"]
    assert record["system_id"] == 1 and record["ended_s"] is None
    assert record["addresses"] == ["127.0.0.1:14601", "127.0.0.1:15601"]
