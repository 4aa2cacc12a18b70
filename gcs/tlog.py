"""``flight.tlog``: every MAVLink packet the ground station sent and received, in order.

The telemetry-log format QGroundControl and MAVProxy write: each packet (the
datagram's bytes, one or more whole MAVLink frames) preceded by an 8-byte
big-endian timestamp in microseconds since the Unix epoch. pymavlink's
``mavutil.mavlink_connection("flight.tlog")`` reads it.

Over UDP the stamps are wall time; in lockstep they are mission time from
:data:`LOCKSTEP_EPOCH_S`, a fixed date in the past (QGroundControl takes a
stamp in the future for a byte-swapped one). The log is written as the run
goes: packets are buffered and written out at least every ``flush_period_s``
wall seconds and at close, so a killed run leaves a log readable up to its
last whole packet.

A SETUP_SIGNING frame is logged with its key blanked (zeros, the CRC made
right again, a signature left as it was): the log never holds a signing key.
"""

from __future__ import annotations

import io
import struct
import time
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import BinaryIO

from protocol.dialect_module import mavlink

TLOG_NAME = "flight.tlog"

#: Lockstep stamps count mission seconds from here: 2000-01-01T00:00:00Z.
LOCKSTEP_EPOCH_S = 946_684_800.0

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Appends timestamped packets to a tlog file; see the module docstring.

    Parameters
    ----------
    file : binary file
        Where the log goes (the run folder's ``flight.tlog``, or a buffer); closed
        by :meth:`close`.
    stamp : callable(now_s) -> seconds since the Unix epoch
        Turns the station's clock into a log time: :func:`wall_stamp` over UDP,
        :func:`lockstep_stamp` in lockstep.
    flush_period_s : float
        Wall seconds between two writes of the buffer to the file.
    wall : callable() -> seconds
        The wall clock the flush period is measured on.
    """

    def __init__(
        self,
        file: BinaryIO,
        stamp: Callable[[float], float],
        *,
        flush_period_s: float = 1.0,
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        self.packets = 0
        self._stamp = stamp
        self._file = file
        self._buffer: list[bytes] = []
        self._flush_period_s = flush_period_s
        self._wall = wall
        self._next_flush_s = wall() + flush_period_s

    def sent(self, data: bytes, now_s: float) -> None:
        """Log a packet the station sent (one frame: the station's own encoding)."""
        self._record(data, now_s)

    def received(self, data: bytes, now_s: float) -> None:
        """Log a datagram the station received: each whole frame in it, garbage left out."""
        if _frame_length(data, 0) == len(data):
            self._record(data, now_s)
            return
        for frame in _frames(data):
            self._record(frame, now_s)

    def _record(self, data: bytes, now_s: float) -> None:
        # MAVLink 2 message id 256 (SETUP_SIGNING) in bytes 7..9 of the header, low first.
        if len(data) > 9 and data[8] == 1 and data[7] == 0 and data[9] == 0 and data[0] == 0xFD:
            data = _blank_key(data)
        buffer = self._buffer
        buffer.append(_STAMP.pack(int(self._stamp(now_s) * 1e6)))
        buffer.append(data)
        self.packets += 1
        # The wall clock is read once per 64 packets: it costs as much as the rest.
        if not self.packets & 63 and self._wall() >= self._next_flush_s:
            self.flush()

    def flush(self) -> None:
        """Write what is buffered to the file (whole packets only)."""
        self._next_flush_s = self._wall() + self._flush_period_s
        if self._buffer:
            self._file.write(b"".join(self._buffer))
            self._buffer.clear()
        self._file.flush()

    def close(self) -> None:
        """Flush and close the file."""
        if not self._file.closed:
            self.flush()
            self._file.close()

    def getvalue(self) -> bytes:
        """Everything logged so far, from a writer on an in-memory buffer (``io.BytesIO``)."""
        self.flush()
        assert isinstance(self._file, io.BytesIO), "only a writer on a buffer has a value"
        return self._file.getvalue()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def wall_stamp(now_s: float) -> float:
    """Over UDP: the wall time the packet was seen, whatever the station's clock."""
    return time.time()


def lockstep_stamp(now_s: float) -> float:
    """In lockstep: the network's clock (mission seconds) from :data:`LOCKSTEP_EPOCH_S`."""
    return LOCKSTEP_EPOCH_S + now_s


def read_tlog(data: bytes) -> tuple[list[tuple[float, bytes]], bool]:
    """Split a tlog into ``(unix_time_s, packet)`` records; second value True if torn.

    A packet's length is read from its MAVLink header (v1 ``0xFE`` or v2 ``0xFD``,
    signature included); the log is torn where a record is cut short or does not
    start a frame, and everything before that point is returned.
    """
    records: list[tuple[float, bytes]] = []
    i, n = 0, len(data)
    while i < n:
        if i + 8 + 2 > n:
            return records, True
        (stamp_us,) = _STAMP.unpack_from(data, i)
        start = i + 8
        length = _frame_length(data, start)
        if length is None or start + length > n:
            return records, True
        records.append((stamp_us / 1e6, data[start : start + length]))
        i = start + length
    return records, False


def _frame_length(data: bytes, start: int) -> int | None:
    """Length of the MAVLink frame the header at ``start`` announces, None if none starts there."""
    if start + 2 > len(data):
        return None
    magic, payload = data[start], data[start + 1]
    if magic == 0xFD:
        if start + 3 > len(data):
            return None
        signed = data[start + 2] & 0x01
        return 12 + payload + (13 if signed else 0)
    if magic == 0xFE:
        return 8 + payload
    return None


_SETUP_SIGNING = mavlink.MAVLink_setup_signing_message
#: Where the key lies in SETUP_SIGNING's payload (after initial_timestamp and the targets).
_KEY_START, _KEY_END = 10, 42


def _blank_key(frame: bytes) -> bytes:
    """A SETUP_SIGNING frame with zeros for its key and a CRC that fits them."""
    payload_len = frame[1]
    end = 10 + payload_len  # header and payload
    if len(frame) < end + 2:
        return frame
    out = bytearray(frame)
    blank_end = min(10 + _KEY_END, end)
    out[10 + _KEY_START : blank_end] = bytes(max(blank_end - 10 - _KEY_START, 0))
    crc = mavlink.x25crc(bytes(out[1:end]))
    crc.accumulate(bytes((_SETUP_SIGNING.crc_extra,)))
    out[end : end + 2] = crc.crc.to_bytes(2, "little")
    return bytes(out)


def _frames(data: bytes) -> list[bytes]:
    """The whole frames of a datagram, skipping bytes that start none (a reader would stop)."""
    frames, i = [], 0
    while i < len(data):
        length = _frame_length(data, i)
        if length is None or i + length > len(data):
            i += 1
            continue
        frames.append(data[i : i + length])
        i += length
    return frames


def open_tlog(
    out_dir: Path, stamp: Callable[[float], float], *, append: bool = False
) -> TlogWriter:
    """The run folder's ``flight.tlog``, stamped by ``stamp``.

    ``append`` goes on with the log there (a resumed run): a tlog is a stream of
    stamped packets, so packets appended after the last whole one read on as one
    log; a packet torn by a kill is cut off first.
    """
    path = out_dir / TLOG_NAME
    if not append:
        return TlogWriter(path.open("wb"), stamp)
    data = path.read_bytes() if path.is_file() else b""
    records, _ = read_tlog(data)
    whole = sum(8 + len(packet) for _, packet in records)
    file = path.open("r+b" if data else "wb")
    file.truncate(whole)
    file.seek(whole)
    return TlogWriter(file, stamp)
