"""Property tests: garbage, mutated frames and arbitrary valid frames on the vehicle's link.

- Random bytes and random mutations of valid frames, fed to the decoder and to
  every server state machine of a vehicle (mission, command, param,
  heartbeat/watchdog, streams), never raise and never change the stored mission.
- Frames that are valid MAVLink 2 but carry arbitrary payloads (any message
  id, any field values), fed straight to every server and to the mission
  client, never raise; the stored mission is always a whole, flyable mission
  and changes only together with an ACCEPTED ACK and a vehicle event.
- An upload whose frames are corrupted at random leaves either the old or
  the new mission, never a mix.
"""

from __future__ import annotations

import struct

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_mission_harness import GCS_ID, OTHER_GCS_ID, make_items

from protocol.codec import Codec
from protocol.commands import CommandServer
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.heartbeat import HeartbeatEmitter, LinkWatchdog
from protocol.mission_client import MissionClient, TransferDone
from protocol.mission_items import ItemRules
from protocol.mission_server import MissionCleared, MissionReplaced, MissionServer
from protocol.node import Node
from protocol.params import ParamServer, ParamStore
from protocol.service import Microservice
from protocol.streams import StreamScheduler

FUZZ = settings(
    max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
MESSAGE_IDS = sorted(mavlink.mavlink_map)
MISSION_IDS = [
    mavlink.MAVLINK_MSG_ID_MISSION_COUNT,
    mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT,
    mavlink.MAVLINK_MSG_ID_MISSION_ITEM,
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST,
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
    mavlink.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
    mavlink.MAVLINK_MSG_ID_MISSION_SET_CURRENT,
    mavlink.MAVLINK_MSG_ID_MISSION_ACK,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT,
    mavlink.MAVLINK_MSG_ID_MISSION_ITEM_REACHED,
    mavlink.MAVLINK_MSG_ID_COMMAND_LONG,
    mavlink.MAVLINK_MSG_ID_COMMAND_INT,
]


class Vehicle:
    """A vehicle's node with every server state machine of the package."""

    def __init__(self) -> None:
        self.mission = MissionServer(1, 1, capacity=50)
        self.mission.load(make_items(4))
        self.before = self.mission.items
        store = ParamStore()
        store.add("WPNAV_RADIUS", 200.0)
        store.add("SYSID_THISMAV", 1, param_type=mavlink.MAV_PARAM_TYPE_INT32)
        self.streams = StreamScheduler(
            {mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0}
        )
        self.services: list[Microservice] = [
            HeartbeatEmitter(),
            LinkWatchdog(),
            CommandServer(
                streams=self.streams, set_mission_current=self.mission.do_set_mission_current
            ),
            ParamServer(store),
            self.streams,
            self.mission,
        ]
        self.node = Node(1, 1, self.services)

    def feed(self, datagram: bytes, now_s: float) -> None:
        self.node.receive_datagram(datagram, ("127.0.0.1", 14550), now_s)
        self.node.handle_timer(now_s)
        self.node.datagrams_to_send(now_s)
        self.node.take_events()


def frames_of(msgs: list[MAVLinkMessage], sender: tuple[int, int] = GCS_ID) -> list[bytes]:
    codec = Codec(*sender)
    return [codec.encode(m) for m in msgs]


def mission_changing_frames() -> list[bytes]:
    """Frames that, intact, change the vehicle's stored mission or current item (the first
    five on their own; the last three as an upload)."""
    items = make_items(2)
    return frames_of(
        [
            mavlink.MAVLink_mission_count_message(1, 1, 0, 0),
            mavlink.MAVLink_mission_clear_all_message(1, 1, 0),
            mavlink.MAVLink_mission_clear_all_message(0, 0, mavlink.MAV_MISSION_TYPE_ALL),
            mavlink.MAVLink_mission_set_current_message(1, 1, 2),
            mavlink.MAVLink_command_long_message(
                1, 1, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 3, 0, 0, 0, 0, 0, 0
            ),
            mavlink.MAVLink_mission_count_message(1, 1, 2, 0),
            *(it.to_message(1, 1) for it in items),
        ]
    )


CHANGERS = mission_changing_frames()


def test_the_intact_frames_do_change_the_mission() -> None:
    # The mutation property below is not vacuous: unmutated, these frames act.
    for frame in CHANGERS[:5]:
        v = Vehicle()
        v.feed(frame, 1.0)
        assert (v.mission.items, v.mission.current) != (v.before, 0), frame.hex()


@FUZZ
@given(st.lists(st.binary(min_size=0, max_size=300), min_size=1, max_size=8))
def test_random_bytes_never_raise_and_never_change_the_mission(datagrams: list[bytes]) -> None:
    v = Vehicle()
    for i, data in enumerate(datagrams):
        v.feed(data, 0.1 * i)
    assert v.mission.items == v.before and v.mission.current == 0


@st.composite
def framelike(draw: st.DrawFn) -> bytes:
    """Bytes that look like MAVLink 2 frames: start bytes, plausible lengths and ids."""
    parts = []
    for _ in range(draw(st.integers(1, 4))):
        length = draw(st.integers(0, 255))
        msgid = draw(st.sampled_from([*MISSION_IDS, 0, 61000, 0xFFFFFF]))
        head = struct.pack(
            "<BBBBBBBHB", 0xFD, length, draw(st.sampled_from([0, 1, 2])), 0, 0, 245, 190,
            msgid & 0xFFFF, msgid >> 16,
        )  # fmt: skip
        parts.append(head + draw(st.binary(min_size=0, max_size=length + 15)))
    return b"".join(parts)


@FUZZ
@given(st.lists(framelike(), min_size=1, max_size=6))
def test_frame_like_garbage_never_raises_and_never_changes_the_mission(
    datagrams: list[bytes],
) -> None:
    v = Vehicle()
    for i, data in enumerate(datagrams):
        v.feed(data, 0.1 * i)
    assert v.mission.items == v.before and v.mission.current == 0


@st.composite
def mutated(draw: st.DrawFn) -> bytes:
    """A mission-changing frame with 1..3 random edits: substitute, delete, insert, truncate."""
    data = bytearray(draw(st.sampled_from(CHANGERS)))
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["substitute", "flip", "delete", "insert", "truncate"]))
        i = draw(st.integers(0, len(data) - 1))
        if kind == "substitute":
            data[i] = (data[i] + draw(st.integers(1, 255))) % 256
        elif kind == "flip":
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif kind == "delete" and len(data) > 1:
            del data[i]
        elif kind == "insert":
            data.insert(max(i, 1), draw(st.integers(0, 255)))
        else:
            del data[max(i, 1) :]
    return bytes(data)


@FUZZ
@given(st.lists(mutated(), min_size=1, max_size=6))
def test_mutated_frames_never_raise_and_never_change_the_mission(datagrams: list[bytes]) -> None:
    v = Vehicle()
    for i, data in enumerate(datagrams):
        v.feed(data, 0.1 * i)
    assert v.mission.items == v.before and v.mission.current == 0


# -- arbitrary valid frames, straight to the state machines ---------------------------------
def valid_frame(msgid: int, payload: bytes, sender: tuple[int, int]) -> bytes:
    """A MAVLink 2 frame with a correct CRC around an arbitrary payload."""
    cls = mavlink.mavlink_map[msgid]
    payload = payload[: cls.unpacker.size]
    head = struct.pack(
        "<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, sender[0], sender[1], msgid & 0xFFFF, msgid >> 16
    )
    crc = mavlink.x25crc(head[1:] + payload)
    crc.accumulate(bytes([cls.crc_extra]))
    return head + payload + struct.pack("<H", crc.crc)


@st.composite
def arbitrary_messages(draw: st.DrawFn) -> list[MAVLinkMessage]:
    rx = Codec(0, 0)
    out = []
    for _ in range(draw(st.integers(1, 25))):
        msgid = draw(st.sampled_from(MISSION_IDS) | st.sampled_from(MESSAGE_IDS))
        sender = draw(st.sampled_from([GCS_ID, OTHER_GCS_ID, (1, 1)]))
        payload = draw(st.binary(min_size=0, max_size=64))
        out.extend(rx.decode_datagram(valid_frame(msgid, payload, sender)))
    return out


F32 = st.floats(width=32)
TARGET = st.sampled_from([0, 1, 2])
SEQ = st.integers(0, 60)
MTYPE = st.sampled_from([0, 0, 0, 1, 2, 255, 7])


@st.composite
def mission_messages(draw: st.DrawFn) -> list[MAVLinkMessage]:
    """Well-formed mission-protocol messages with drawn fields, mostly addressed to us."""
    rx = Codec(0, 0)
    codecs = {ids: Codec(*ids) for ids in (GCS_ID, OTHER_GCS_ID)}
    out = []
    for _ in range(draw(st.integers(1, 40))):
        t = (draw(TARGET), draw(TARGET))
        kind = draw(st.integers(0, 9))
        if kind == 0:
            msg = mavlink.MAVLink_mission_count_message(*t, draw(st.integers(0, 60)), draw(MTYPE))
        elif kind in (1, 2):
            frame = draw(st.sampled_from([6, 5, 3, 0, 1, 2, 11]))
            msg = mavlink.MAVLink_mission_item_int_message(
                *t, draw(SEQ), frame, draw(st.sampled_from([16, 16, 21, 178, 0xFFFF])),
                draw(st.integers(0, 1)), 1, draw(F32), draw(F32), draw(F32), draw(F32),
                draw(st.integers(-(2**31), 2**31 - 1)), draw(st.integers(-(2**31), 2**31 - 1)),
                draw(F32), draw(MTYPE),
            )  # fmt: skip
        elif kind == 3:
            msg = mavlink.MAVLink_mission_request_int_message(*t, draw(SEQ), draw(MTYPE))
        elif kind == 4:
            msg = mavlink.MAVLink_mission_request_message(*t, draw(SEQ), draw(MTYPE))
        elif kind == 5:
            msg = mavlink.MAVLink_mission_request_list_message(*t, draw(MTYPE))
        elif kind == 6:
            msg = mavlink.MAVLink_mission_clear_all_message(*t, draw(MTYPE))
        elif kind == 7:
            msg = mavlink.MAVLink_mission_set_current_message(*t, draw(SEQ))
        elif kind == 8:
            msg = mavlink.MAVLink_mission_ack_message(*t, draw(st.integers(0, 20)), draw(MTYPE))
        else:
            msg = mavlink.MAVLink_command_long_message(
                *t, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 0, draw(F32), 0, 0, 0, 0, 0, 0
            )
        sender = draw(st.sampled_from([GCS_ID, OTHER_GCS_ID]))
        out.extend(rx.decode_datagram(codecs[sender].encode(msg)))
    return out


def check_mission(server: MissionServer) -> None:
    items = server.items
    rules = ItemRules()
    assert len(items) <= server.capacity
    assert [it.seq for it in items] == list(range(len(items)))
    assert all(rules.check(it) == mavlink.MAV_MISSION_ACCEPTED for it in items)
    assert server.current == 0 or 0 <= server.current < len(items)


@FUZZ
@given(
    arbitrary_messages() | mission_messages(),
    st.lists(st.floats(0.0, 0.6), min_size=1, max_size=25),
)
def test_arbitrary_valid_frames_never_raise_and_only_whole_missions_are_stored(
    msgs: list[MAVLinkMessage], steps: list[float]
) -> None:
    v = Vehicle()
    now = 0.0
    for i, msg in enumerate(msgs):
        before = v.mission.items
        for service in v.services:
            service.handle_message(msg, now)
        now += steps[i % len(steps)]
        for service in v.services:
            deadline = service.get_timer()
            if deadline is not None and deadline <= now:
                service.handle_timer(now)
        sent = v.mission.take_messages()
        events = v.mission.take_events()
        for service in v.services:
            service.take_messages()
            service.take_events()
        check_mission(v.mission)
        if v.mission.items != before:
            accepted = [m for m in sent if m.get_type() == "MISSION_ACK" and m.type == 0]
            assert accepted, "the mission changed without an ACCEPTED ACK"
            assert any(isinstance(e, MissionReplaced | MissionCleared) for e in events)


@FUZZ
@given(arbitrary_messages(), st.lists(st.floats(0.0, 3.0), min_size=1, max_size=25))
def test_arbitrary_valid_frames_never_break_the_mission_client(
    msgs: list[MAVLinkMessage], steps: list[float]
) -> None:
    client = MissionClient(1, 1, own_system_id=245, own_component_id=190)
    tokens = [client.upload(make_items(3), 0.0), client.download(0.0), client.clear(0.0)]
    tokens.append(client.set_current(1, 0.0))
    now = 0.0
    done: list[int] = []
    for i, msg in enumerate(msgs):
        client.handle_message(msg, now)
        now += steps[i % len(steps)]
        deadline = client.get_timer()
        if deadline is not None and deadline <= now:
            client.handle_timer(now)
        client.take_messages()
        done += [e.token for e in client.take_events() if isinstance(e, TransferDone)]
    assert len(done) == len(set(done)) and set(done) <= set(tokens)
    # Whatever happened, time alone ends everything.
    for _ in range(200):
        deadline = client.get_timer()
        if deadline is None:
            break
        client.handle_timer(deadline)
        done += [e.token for e in client.take_events() if isinstance(e, TransferDone)]
    assert sorted(done) == tokens and not client.busy


# -- atomic upload under corruption ---------------------------------------------------------
@FUZZ
@given(st.lists(st.booleans(), min_size=6, max_size=6), st.integers(0, 2**32 - 1))
def test_an_upload_with_corrupted_frames_leaves_the_old_or_the_new_mission(
    corrupt: list[bool], salt: int
) -> None:
    v = Vehicle()
    new = make_items(5, current=0)
    msgs = [mavlink.MAVLink_mission_count_message(1, 1, 5, 0)] + [it.to_message(1, 1) for it in new]
    for i, (frame, bad) in enumerate(zip(frames_of(msgs), corrupt, strict=True)):
        if bad:
            data = bytearray(frame)
            data[(salt >> i) % len(data)] ^= 0x5A
            frame = bytes(data)
        v.feed(frame, 0.01 * i)
    assert v.mission.items in (v.before, tuple(new))
    assert (v.mission.items == tuple(new)) == (not any(corrupt))
