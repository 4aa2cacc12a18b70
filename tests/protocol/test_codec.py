"""Codec: MAVLink 2 frames with an advancing sequence; datagrams decoded on their own."""

from __future__ import annotations

import math
import random

from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.codec import Codec
from protocol.dialect_module import mavlink


def sample_messages() -> list[mavlink.MAVLink_message]:
    return [
        mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_HELICOPTER, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 3, 3
        ),
        mavlink.MAVLink_global_position_int_message(
            1000, 558721000, -42882000, 1228650, 1228650, 4208, -12, 0, 9000
        ),
        mavlink.MAVLink_mission_item_int_message(
            3,
            1,
            7,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            mavlink.MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0.0,
            200.0,
            0.0,
            math.nan,
            558721000,
            -42882000,
            1228.65,
            0,
        ),
        mavlink.MAVLink_primary_sensor_message(1234, 558721000, -42882000, 10.5, -3.0, 0.25, 250.0),
        mavlink.MAVLink_proximity_state_message(1234, 1, 0, 120.0, math.nan, 300.0, -90.0),
    ]


def test_encode_gives_mavlink2_frames_with_our_ids_and_an_advancing_sequence() -> None:
    codec = Codec(3, 1)
    seqs = []
    for i in range(260):
        frame = codec.encode(sample_messages()[i % 5])
        assert frame[0] == mavlink.PROTOCOL_MARKER_V2
        assert (frame[5], frame[6]) == (3, 1)  # sysid, compid in the v2 header
        seqs.append(frame[4])
    assert seqs[:3] == [0, 1, 2]
    assert seqs[255:257] == [255, 0]  # wraps at 256
    assert codec.sent_count == 260


def test_every_project_message_round_trips() -> None:
    tx, rx = Codec(3, 1), Codec(255, 190)
    for msg in sample_messages():
        (back,) = rx.decode_datagram(tx.encode(msg))
        assert back.get_type() == msg.get_type()
        assert back.get_srcSystem() == 3 and back.get_srcComponent() == 1
        for name in msg.get_fieldnames():
            a, b = getattr(msg, name), getattr(back, name)
            if isinstance(a, float):  # floats travel as float32; NaN == NaN here
                assert math.isclose(a, b, rel_tol=1e-6) or (math.isnan(a) and math.isnan(b)), name
            else:
                assert a == b, name
    assert rx.received_count == 5 and rx.bad_count == 0


def test_several_frames_in_one_datagram_all_decode() -> None:
    tx, rx = Codec(1, 1), Codec(255, 190)
    data = b"".join(tx.encode(msg) for msg in sample_messages())
    assert [m.get_type() for m in rx.decode_datagram(data)] == [
        m.get_type() for m in sample_messages()
    ]


def test_truncated_frame_does_not_poison_the_next_datagram() -> None:
    tx, rx = Codec(1, 1), Codec(255, 190)
    frame = tx.encode(sample_messages()[1])
    assert rx.decode_datagram(frame[:-5]) == []
    assert rx.bad_count >= 1
    (msg,) = rx.decode_datagram(tx.encode(sample_messages()[0]))
    assert msg.get_type() == "HEARTBEAT"


def test_bad_crc_is_counted_and_the_scan_resyncs_on_the_next_frame() -> None:
    tx, rx = Codec(1, 1), Codec(255, 190)
    broken = bytearray(tx.encode(sample_messages()[1]))
    broken[12] ^= 0xFF  # a payload byte: the CRC no longer matches
    good = tx.encode(sample_messages()[0])
    msgs = rx.decode_datagram(b"junk" + bytes(broken) + good)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"]
    assert rx.bad_count >= 2  # the junk and the broken frame


def test_mavlink1_frames_are_understood() -> None:
    v1 = mavlink.MAVLink(None, 9, 1)
    frame = sample_messages()[0].pack(v1, force_mavlink1=True)
    assert frame[0] == mavlink.PROTOCOL_MARKER_V1
    (msg,) = Codec(255, 190).decode_datagram(frame)
    assert msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == 9


def test_unknown_message_id_is_counted_bad_not_returned() -> None:
    tx, rx = Codec(1, 1), Codec(255, 190)
    frame = bytearray(tx.encode(sample_messages()[0]))
    frame[7:10] = (0xFE, 0xFF, 0x00)  # msgid 65534: not in the dialect
    assert rx.decode_datagram(bytes(frame)) == []
    assert rx.bad_count == 1


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400))
def test_random_bytes_never_raise(data: bytes) -> None:
    rx = Codec(255, 190)
    msgs = rx.decode_datagram(data)
    assert isinstance(msgs, list)


@settings(max_examples=300, deadline=None)
@given(
    st.integers(0, 4),
    st.lists(st.tuples(st.integers(0, 200), st.integers(0, 255)), max_size=6),
    st.integers(0, 60),
)
def test_mutated_valid_frames_never_raise(
    which: int, flips: list[tuple[int, int]], cut: int
) -> None:
    frame = bytearray(Codec(1, 1).encode(sample_messages()[which]))
    for pos, value in flips:
        if frame:
            frame[pos % len(frame)] = value
    data = bytes(frame[: max(0, len(frame) - cut)])
    rx = Codec(255, 190)
    msgs = rx.decode_datagram(data + data)
    assert len(msgs) <= 2


def _example(cls: type, rng: random.Random) -> mavlink.MAVLink_message:
    """An instance of any generated message class, with varied field values."""
    args: list[object] = []
    for i, name in enumerate(cls.fieldnames):  # type: ignore[attr-defined]
        ftype = cls.fieldtypes[i]  # type: ignore[attr-defined]
        alen = cls.array_lengths[cls.ordered_fieldnames.index(name)]  # type: ignore[attr-defined]

        def one(ftype: str = ftype) -> float | int:
            if ftype in ("float", "double"):
                return rng.choice([0.0, 1.5, -2.25, 1e9])
            return rng.choice([0, 1, 200]) if ftype.startswith("uint") else rng.choice([0, -1, 100])

        if ftype == "char":
            args.append(bytes(rng.choice(b"ABC") for _ in range(rng.randint(0, alen or 1))))
        elif alen:
            args.append([one() for _ in range(alen)])
        else:
            args.append(one())
    return cls(*args)


def test_encode_is_byte_identical_to_pymavlink_for_every_dialect_message() -> None:
    rng = random.Random(1)
    for cls in mavlink.mavlink_map.values():
        for k in range(4):
            msg = _example(cls, rng)
            mav = mavlink.MAVLink(None, 3, 1)
            mav.seq = 70 * k
            expected = msg.pack(mav)
            codec = Codec(3, 1)
            codec._mav.seq = 70 * k
            assert codec.encode(msg) == expected, cls.msgname
            assert msg.get_seq() == 70 * k and msg.get_srcSystem() == 3
            assert bytes(msg.get_msgbuf()) == expected
    assert len(mavlink.mavlink_map) > 200
