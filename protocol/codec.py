"""MAVLink 2 framing for one endpoint: encode with an advancing sequence, decode datagrams.

``Codec`` wraps one generated ``mavlink.MAVLink`` object (no file, no
callbacks, no environment lookups) and adds the two things a datagram
transport needs:

- ``encode(msg)`` packs a MAVLink 2 frame with this endpoint's system and
  component ids and advances the sequence number by one per frame (pymavlink's
  ``pack`` alone does not; only its ``send`` does).
- ``decode_datagram(data)`` decodes every frame of one datagram on its own:
  nothing is carried over to the next datagram, so a truncated frame cannot
  poison what follows. ``decode_frames(data)`` also says where a frame cut
  off by the end of the data starts, for a caller that joins it to the
  sender's next datagram (``Node`` does). It never raises. Frames that cannot be used (garbage
  bytes, bad CRC, bad length or flags, truncated, unknown message id) are
  counted in ``bad_count`` and skipped; after a bad frame the scan resyncs
  on the next start-of-frame byte, as MAVLink's C parser does. A frame whose
  message id is in ``ignored_ids`` (the owner handles no such message) is
  checked (length, CRC with CRC_EXTRA) and counted in ``ignored_count`` but
  not unpacked: a station that only logs a vehicle's VFR_HUD and
  DISTANCE_SENSOR spent a third of its decoding on them.

The frame scan is done here rather than with pymavlink's byte-at-a-time
``parse_buffer``; each candidate frame is then checked and unpacked by the
generated ``MAVLink.decode`` (CRC with CRC_EXTRA, length, payload), so the
wire semantics are pymavlink's. MAVLink 1 frames are decoded too (tools
that fall back to v1 still reach us); we only ever send MAVLink 2.
"""

from __future__ import annotations

import struct

from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.signing import SigningSession

_STX_V2 = mavlink.PROTOCOL_MARKER_V2  # 0xFD
_STX_V1 = mavlink.PROTOCOL_MARKER_V1  # 0xFE
_V2_OVERHEAD = 12  # 10-byte header + 2-byte CRC
_V1_OVERHEAD = 8  # 6-byte header + 2-byte CRC
_SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
_IFLAG_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
_UNKNOWN = mavlink.MAVLink_unknown
_HEADER_V2 = struct.Struct("<BBBBBBBHB")  # stx, len, incompat, compat, seq, sys, comp, id
_CRC = struct.Struct("<H")
_crc16 = mavlink.mcrf4xx  # fastcrc's CRC-16/MCRF4XX, as the generated module uses
_Header = mavlink.MAVLink_header


class Codec:
    """Encoder and datagram decoder of one MAVLink system/component.

    ``system_id`` and ``component_id`` go into the header of every encoded
    frame. Counters: ``sent_count`` (frames encoded), ``received_count``
    (frames decoded), ``bad_count`` (unusable frames or garbage runs),
    ``ignored_count`` (whole frames of an id in ``ignored_ids``, not decoded).
    """

    __slots__ = (
        "_decode",
        "_flags",
        "_mav",
        "_msg",
        "_unix_time_s",
        "bad_count",
        "ignored_count",
        "ignored_ids",
        "received_count",
        "sent_count",
        "signing",
    )

    def __init__(
        self, system_id: int, component_id: int, signing: SigningSession | None = None
    ) -> None:
        if not (0 <= system_id <= 255 and 0 <= component_id <= 255):
            raise ValueError(f"system/component id out of 0..255: {system_id}/{component_id}")
        self._mav = mavlink.MAVLink(None, system_id, component_id)
        self._mav.robust_parsing = True
        self._decode = self._mav.decode
        self._msg: MAVLinkMessage | None = None
        self.signing: SigningSession | None = None
        """Signs every encoded frame when set (``protocol.signing``; see ``use_signing``)."""
        self._flags = 0
        self.use_signing(signing)
        self._unix_time_s: float | None = None
        self.sent_count = 0
        self.received_count = 0
        self.bad_count = 0
        self.ignored_count = 0
        self.ignored_ids: frozenset[int] = frozenset()
        """Message ids checked and counted but not decoded (without fastcrc, decoded too)."""

    def use_signing(self, signing: SigningSession | None) -> None:
        """Sign every frame from now on with ``signing`` (None: stop signing)."""
        self.signing = signing
        self._flags = 0 if signing is None else _IFLAG_SIGNED

    @property
    def system_id(self) -> int:
        return int(self._mav.srcSystem)

    @property
    def component_id(self) -> int:
        return int(self._mav.srcComponent)

    @property
    def seq(self) -> int:
        """Sequence number the next encoded frame will carry (0..255)."""
        return int(self._mav.seq)

    def encode(self, msg: MAVLinkMessage, unix_time_s: float | None = None) -> bytes:
        """One MAVLink 2 frame for ``msg``, from this system/component; advances seq.

        With ``signing`` set the frame is signed, stamped with the wall clock
        ``unix_time_s`` (Unix seconds) when that is ahead of the last stamp.

        The payload comes from the generated ``msg.pack`` (field order, arrays,
        strings, CRC_EXTRA all as generated); the framing is done by
        ``_frame``, a leaner equivalent of pymavlink's ``MAVLink_message._pack``
        (MAVLink 2, unsigned), hooked in for this one call. The bytes are the
        same as pymavlink's (a test holds this) and so are the message's
        header, payload, buffer and CRC afterwards.
        """
        mav = self._mav
        if _crc16 is None:  # no fastcrc: pymavlink's own framing
            signing = self.signing
            if signing is None:
                frame = msg.pack(mav)
            else:
                state = mav.signing
                state.secret_key, state.link_id = signing.key.secret, signing.link_id
                state.timestamp, state.sign_outgoing = signing.next_stamp(unix_time_s), True
                try:
                    frame = msg.pack(mav)
                finally:  # a key on the decoder would make pymavlink judge what we receive
                    state.secret_key, state.sign_outgoing = None, False
        else:
            self._msg = msg
            self._unix_time_s = unix_time_s
            msg._pack = self._frame
            try:
                frame = msg.pack(mav)
            finally:
                del msg._pack
                self._msg = None
        mav.seq = (mav.seq + 1) & 0xFF
        self.sent_count += 1
        return frame

    def _frame(
        self, mav: mavlink.MAVLink, crc_extra: int, payload: bytes, force_mavlink1: bool = False
    ) -> bytes:
        msg = self._msg
        assert msg is not None and _crc16 is not None
        # MAVLink 2 drops trailing zero bytes of the payload, keeping at least one.
        payload = payload.rstrip(b"\x00") or payload[:1]
        msg_id = msg._header.msgId
        seq, sysid, compid = mav.seq, mav.srcSystem, mav.srcComponent
        flags = self._flags
        header = _HEADER_V2.pack(
            _STX_V2, len(payload), flags, 0, seq, sysid, compid, msg_id & 0xFFFF, msg_id >> 16
        )
        body = header + payload
        crc = _crc16(body[1:] + bytes((crc_extra,)), 0xFFFF)
        frame = body + _CRC.pack(crc)
        if flags:
            assert self.signing is not None
            frame = self.signing.sign(frame, self._unix_time_s)
        msg._header = _Header(msg_id, flags, 0, len(payload), seq, sysid, compid)
        msg._payload = payload
        msg._msgbuf = bytearray(frame)
        msg._crc = crc
        return frame

    def decode_datagram(self, data: bytes) -> list[MAVLinkMessage]:
        """Every valid frame in ``data``, in order. Never raises; counts bad frames."""
        out, _ = self._scan(data, keep_tail=False)
        return out

    def decode_frames(self, data: bytes) -> tuple[list[MAVLinkMessage], int]:
        """Like ``decode_datagram``, but a frame cut off by the end of ``data`` is kept.

        Returns the frames and the index where an unfinished frame starts
        (``len(data)`` if there is none). The bytes from there on are not
        counted bad: the caller keeps them and puts them before the next
        datagram from the same sender (a serial-to-UDP bridge cuts frames).
        """
        return self._scan(data, keep_tail=True)

    def _scan(self, data: bytes, *, keep_tail: bool) -> tuple[list[MAVLinkMessage], int]:
        if type(data) is not bytes:
            data = bytes(data)
        out: list[MAVLinkMessage] = []
        n = len(data)
        i = 0
        bad = 0
        # A start byte whose frame runs past the end: the tail, unless a whole
        # frame is found behind it (then it was a false start). ``bad_before_tail``
        # is the count without it and what the scan found inside it.
        tail = n
        bad_before_tail = 0
        decode = self._decode
        ignored = self.ignored_ids if _crc16 is not None else None
        skipped = 0
        while i < n:
            stx = data[i]
            if stx == _STX_V2:
                if n - i < _V2_OVERHEAD:
                    if tail == n:
                        tail, bad_before_tail = i, bad
                    bad += 1
                    break
                flags = data[i + 2]
                if flags & ~_IFLAG_SIGNED:
                    bad += 1
                    i = self._resync(data, i + 1)
                    continue
                end = i + data[i + 1] + _V2_OVERHEAD
                if flags & _IFLAG_SIGNED:
                    end += _SIGNATURE_LEN
            elif stx == _STX_V1:
                if n - i < _V1_OVERHEAD:
                    if tail == n:
                        tail, bad_before_tail = i, bad
                    bad += 1
                    break
                end = i + data[i + 1] + _V1_OVERHEAD
            else:
                bad += 1
                i = self._resync(data, i + 1)
                continue
            if end > n:
                # Truncated frame: its bytes may hide a whole frame behind a
                # false start byte, so look again one byte on.
                if tail == n:
                    tail, bad_before_tail = i, bad
                bad += 1
                i = self._resync(data, i + 1)
                continue
            if ignored:
                msg_id = (
                    data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
                    if stx == _STX_V2
                    else data[i + 5]
                )
                if msg_id in ignored and _whole_frame(data, i, end, stx, msg_id):
                    skipped += 1
                    tail = n
                    i = end
                    continue
            try:
                msg = decode(bytearray(data[i:end]))
            except Exception:
                bad += 1
                i = self._resync(data, i + 1)
                continue
            if type(msg) is _UNKNOWN:
                bad += 1
                i = end
                continue
            tail = n  # a whole frame after a truncated start: that start was false
            out.append(msg)
            i = end
        if keep_tail and tail < n:
            bad = bad_before_tail
        else:
            tail = n
        if bad:
            self.bad_count += bad
        if skipped:
            self.ignored_count += skipped
        self.received_count += len(out)
        return out, tail

    @staticmethod
    def _resync(data: bytes, start: int) -> int:
        """Index of the next start-of-frame byte at or after ``start`` (or len)."""
        v2 = data.find(b"\xfd", start)
        v1 = data.find(b"\xfe", start)
        if v2 < 0:
            return v1 if v1 >= 0 else len(data)
        if v1 < 0:
            return v2
        return min(v1, v2)


def _whole_frame(data: bytes, start: int, end: int, stx: int, msg_id: int) -> bool:
    """Whether ``data[start:end]`` is a frame of a known ``msg_id`` with a right CRC."""
    msgtype = mavlink.mavlink_map.get(msg_id)
    if msgtype is None or _crc16 is None:
        return False
    crc_at = end - 2
    if stx == _STX_V2 and data[start + 2] & _IFLAG_SIGNED:
        crc_at -= _SIGNATURE_LEN
    body = data[start + 1 : crc_at] + bytes((msgtype.crc_extra,))
    return bool(_crc16(body, 0xFFFF) == (data[crc_at] | data[crc_at + 1] << 8))
