"""Message signing: keys, stamps, signing and verifying, against pymavlink's signing."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as pymav

from protocol.codec import Codec
from protocol.dialect_module import mavlink
from protocol.signing import (
    MAX_STREAMS,
    SIGNING_EPOCH_UNIX_S,
    STAMP_UNITS_PER_S,
    KeyFileError,
    SigningKey,
    SigningSession,
    Verdict,
    key_from_text,
    read_key_file,
    stamp_of_unix_time,
)

KEY = SigningKey(hashlib.sha256(b"puma fleet").digest())
OTHER_KEY = SigningKey(hashlib.sha256(b"someone else").digest())
T0 = 200_000_000_000  # about 23 days after 2015-01-01, in 10 us units


def pymavlink_peer(
    key: SigningKey | None, *, system: int = 255, link_id: int = 0, stamp: int = T0
) -> pymav.MAVLink:
    mav = pymav.MAVLink(None, system, 190)
    if key is not None:
        mav.signing.secret_key = key.secret
        mav.signing.link_id = link_id
        mav.signing.timestamp = stamp
        mav.signing.sign_outgoing = True
    return mav


def heartbeat(mav: pymav.MAVLink, *, mavlink1: bool = False) -> bytes:
    msg = mav.heartbeat_encode(pymav.MAV_TYPE_GCS, pymav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    frame = msg.pack(mav, force_mavlink1=mavlink1)
    mav.seq = (mav.seq + 1) & 0xFF
    return frame


def command(mav: pymav.MAVLink) -> bytes:
    msg = mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    frame = msg.pack(mav)
    mav.seq = (mav.seq + 1) & 0xFF
    return frame


def test_signed_frames_are_byte_for_byte_pymavlinks() -> None:
    codec = Codec(255, 190, SigningSession(KEY, link_id=3, last_stamp=T0 - 1))
    peer = pymavlink_peer(KEY, link_id=3)
    for _ in range(3):
        msg = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
        theirs = heartbeat(peer)
        assert codec.encode(msg) == theirs
        msg = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        assert codec.encode(msg) == command(peer)


def test_pymavlink_accepts_what_a_session_signs() -> None:
    codec = Codec(1, 1, SigningSession(KEY))
    frame = codec.encode(mavlink.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3), 1.7e9)
    receiver = pymavlink_peer(KEY)
    msg = receiver.decode(bytearray(frame))
    assert msg.get_signed() and receiver.signing.goodsig_count == 1
    assert int.from_bytes(frame[-12:-6], "little") == stamp_of_unix_time(1.7e9)


def test_a_pymavlink_signed_frame_is_obeyed_once_then_replayed() -> None:
    session = SigningSession(KEY)
    frame = command(pymavlink_peer(KEY))
    assert session.verify(frame) is Verdict.SIGNED
    assert session.verify(frame) is Verdict.REPLAYED
    assert (session.counters.signed, session.counters.replayed) == (1, 1)


def test_stamps_must_rise_per_stream_and_streams_are_per_system_component_link() -> None:
    session = SigningSession(KEY)
    assert session.verify(command(pymavlink_peer(KEY, stamp=T0 + 10))) is Verdict.SIGNED
    # The same stream with an older stamp: refused; another link id or system: its own stream.
    assert session.verify(command(pymavlink_peer(KEY, stamp=T0 + 5))) is Verdict.REPLAYED
    assert session.verify(command(pymavlink_peer(KEY, stamp=T0 + 5, link_id=1))) is Verdict.SIGNED
    assert session.verify(command(pymavlink_peer(KEY, stamp=T0 + 5, system=254))) is Verdict.SIGNED
    assert session.verify(command(pymavlink_peer(KEY, stamp=T0 + 11))) is Verdict.SIGNED


def test_one_flipped_byte_anywhere_is_a_bad_signature() -> None:
    frame = command(pymavlink_peer(KEY))
    for i in range(1, len(frame)):
        if i == 2:
            continue  # the signed flag itself: unsigned then (and the start marker)
        session = SigningSession(KEY)
        flipped = bytearray(frame)
        flipped[i] ^= 0x01
        assert session.verify(flipped) is Verdict.BAD_SIGNATURE, i
    session = SigningSession(KEY)
    flipped = bytearray(frame)
    flipped[2] ^= 0x01
    assert session.verify(flipped) is Verdict.UNSIGNED


def test_unsigned_wrong_key_and_mavlink1_frames_are_refused() -> None:
    session = SigningSession(KEY)
    assert session.verify(heartbeat(pymavlink_peer(None))) is Verdict.UNSIGNED
    assert session.verify(heartbeat(pymavlink_peer(None), mavlink1=True)) is Verdict.UNSIGNED
    assert session.verify(heartbeat(pymavlink_peer(OTHER_KEY))) is Verdict.BAD_SIGNATURE
    counters = session.counters
    assert (counters.signed, counters.unsigned, counters.bad_signature) == (0, 2, 1)


def test_a_forged_future_stamp_does_not_block_the_real_stream() -> None:
    # pymavlink stores the stamp before it checks the signature: one forged
    # frame with a stamp far ahead locks the real sender out. Not here.
    forged = command(pymavlink_peer(OTHER_KEY, stamp=T0 + 10**12))
    real = command(pymavlink_peer(KEY))
    session = SigningSession(KEY)
    assert session.verify(forged) is Verdict.BAD_SIGNATURE
    assert session.verify(real) is Verdict.SIGNED
    victim = pymavlink_peer(KEY)
    with pytest.raises(pymav.MAVError):
        victim.decode(bytearray(forged))
    with pytest.raises(pymav.MAVError):  # pymavlink's lock-out, which we do not inherit
        victim.decode(bytearray(real))


def test_a_correctly_signed_future_stamp_moves_its_stream_forward() -> None:
    session = SigningSession(KEY)
    assert session.verify(command(pymavlink_peer(KEY, stamp=T0 + 10**9))) is Verdict.SIGNED
    assert session.verify(command(pymavlink_peer(KEY, stamp=T0 + 1))) is Verdict.REPLAYED


def test_a_new_stream_more_than_a_minute_behind_the_newest_is_refused() -> None:
    minute = 60 * STAMP_UNITS_PER_S
    session = SigningSession(KEY, last_stamp=T0)
    old = command(pymavlink_peer(KEY, stamp=T0 - minute - 1))
    assert session.verify(old) is Verdict.REPLAYED
    recent = command(pymavlink_peer(KEY, stamp=T0 - minute, system=254))
    assert session.verify(recent) is Verdict.SIGNED
    # The newest accepted stamp counts as well as our own.
    assert session.verify(command(pymavlink_peer(KEY, stamp=T0 + 2 * minute, system=9))) is (
        Verdict.SIGNED
    )
    assert session.verify(command(pymavlink_peer(KEY, stamp=T0 + 1, system=8))) is Verdict.REPLAYED


def test_the_stream_table_is_bounded_and_the_longest_idle_stream_goes_first() -> None:
    assert MAX_STREAMS == 1024
    session = SigningSession(KEY, max_streams=2)
    a = command(pymavlink_peer(KEY, system=1))
    assert session.verify(a) is Verdict.SIGNED
    assert session.verify(command(pymavlink_peer(KEY, system=2))) is Verdict.SIGNED
    assert session.verify(command(pymavlink_peer(KEY, system=2, stamp=T0 + 1))) is Verdict.SIGNED
    assert session.verify(command(pymavlink_peer(KEY, system=3))) is Verdict.SIGNED
    assert session.stream_count == 2
    # 2 was kept; 1 was forgotten (a new stream within the minute again).
    assert session.verify(command(pymavlink_peer(KEY, system=2, stamp=T0 + 1))) is (
        Verdict.REPLAYED
    )
    assert session.verify(a) is Verdict.SIGNED


@given(st.lists(st.floats(0, 4e9, allow_nan=False), min_size=1, max_size=30), st.integers(0, 2**40))
def test_stamps_only_rise_and_follow_the_clock_when_it_is_ahead(
    clock_s: list[float], last: int
) -> None:
    session = SigningSession(KEY, last_stamp=last)
    previous = last
    for now in clock_s:
        stamp = session.next_stamp(now)
        assert stamp == max(previous + 1, stamp_of_unix_time(now))
        previous = stamp


def test_stamp_epoch_is_2015_in_10_microsecond_units() -> None:
    assert stamp_of_unix_time(SIGNING_EPOCH_UNIX_S) == 0
    assert stamp_of_unix_time(SIGNING_EPOCH_UNIX_S + 1.5) == 150_000
    assert stamp_of_unix_time(0.0) == 0


def test_a_key_is_64_hex_digits_or_the_sha256_of_a_passphrase() -> None:
    assert key_from_text("ab" * 32 + "\n").secret == bytes.fromhex("ab" * 32)
    # MAVProxy's `signing key PASS`: SHA-256 of the passphrase.
    assert key_from_text("my passphrase\n").secret == hashlib.sha256(b"my passphrase").digest()
    assert key_from_text("z" * 64).secret == hashlib.sha256(b"z" * 64).digest()
    with pytest.raises(ValueError):
        key_from_text(" \n")


def test_keys_and_sessions_never_show_the_secret() -> None:
    assert KEY.secret.hex() not in repr(KEY) and str(KEY.secret) not in repr(KEY)
    assert KEY.secret.hex() not in repr(SigningSession(KEY))


def test_a_key_file_readable_by_others_warns_and_errors_never_quote_it(tmp_path: Path) -> None:
    path = tmp_path / "key"
    path.write_text("correct horse\n")
    os.chmod(path, 0o600)
    loaded = read_key_file(path)
    assert loaded.key == key_from_text("correct horse") and loaded.warnings == ()
    os.chmod(path, 0o644)
    (warning,) = read_key_file(path).warnings
    assert str(path) in warning and "other users" in warning
    path.write_bytes(b"\xff\xfe secret \n")
    with pytest.raises(KeyFileError) as bad:
        read_key_file(path)
    assert str(path) in str(bad.value) and "secret" not in str(bad.value)
    with pytest.raises(KeyFileError, match="cannot read"):
        read_key_file(tmp_path / "missing")
