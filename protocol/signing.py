"""MAVLink 2 message signing (mavlink.io, "Message Signing"), sans-I/O.

A signed frame carries 13 more bytes after its CRC: the link id (1 byte),
a 48-bit timestamp (little-endian, in 10 microsecond units since
2015-01-01 00:00:00 UTC) and the first 6 bytes of
SHA-256(secret key + every byte of the frame from the start marker to the
timestamp). The header's incompatibility flag 0x01 says the block is there;
it is covered by the CRC, so a frame is flagged before its CRC is computed
(``Codec`` does that) and the signature appended here.

``SigningSession`` holds one key's state on one endpoint:

- ``sign(frame, unix_time_s)`` appends the signature block. The timestamp
  is the wall clock when it is ahead of the last stamp sent, else the last
  stamp plus one, so it never goes backwards, not even across a restart when
  the caller passes the last stamp of the previous run (``last_stamp``).
- ``verify(frame)`` says whether an incoming frame is to be obeyed. The
  signature is checked *before* anything is stored, so a forged frame with a
  future timestamp cannot block a real stream (pymavlink stores the stamp
  first). Replay protection is per (system, component, link id) stream: a
  stamp not above the stream's last is a replay; a stream not seen before
  is refused when its stamp is more than ``NEW_STREAM_WINDOW_S`` (60 s)
  behind the newest stamp this session sent or accepted. At most
  ``MAX_STREAMS`` streams are remembered; the one updated longest ago goes
  first (only correctly signed frames make streams, so only key holders can
  push others out).

Key files (``read_key_file``) hold either 64 hex digits (the 32-byte key) or
a passphrase, whose SHA-256 is the key, as MAVProxy's ``signing key PASS``
and QGroundControl derive it. A ``SigningKey`` never shows its bytes in a
``repr``, and no error message here quotes a key file's content.
"""

from __future__ import annotations

import enum
import hashlib
import os
import stat
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

SIGNING_EPOCH_UNIX_S = 1_420_070_400
"""2015-01-01 00:00:00 UTC as a Unix time, the origin of signing timestamps."""
STAMP_UNITS_PER_S = 100_000
"""Signing timestamps count 10 microsecond units."""
NEW_STREAM_WINDOW_S = 60.0
"""A new stream more than this far behind the newest stamp is refused (the spec's minute)."""
MAX_STREAMS = 1024
"""Streams (system, component, link id) whose last stamp is remembered."""
SIGNATURE_BLOCK_LEN = 13
"""Link id (1) + timestamp (6) + signature (6) bytes after a signed frame's CRC."""
IFLAG_SIGNED = 0x01
"""Incompatibility flag of a signed MAVLink 2 frame."""
KEY_LEN = 32

_STX_V2 = 0xFD
_MIN_SIGNED_LEN = 12 + SIGNATURE_BLOCK_LEN  # header, CRC, signature block
_STAMP_MAX = (1 << 48) - 1
_NEW_STREAM_WINDOW = int(NEW_STREAM_WINDOW_S * STAMP_UNITS_PER_S)
_sha256 = hashlib.sha256


class KeyFileError(ValueError):
    """A key file that cannot be used (the message names the file, never its content)."""


@dataclass(frozen=True)
class SigningKey:
    """A 32-byte MAVLink signing key; its ``repr`` hides the bytes."""

    secret: bytes = field(repr=False)

    def __post_init__(self) -> None:
        if len(self.secret) != KEY_LEN:
            raise ValueError(f"a signing key has {KEY_LEN} bytes, not {len(self.secret)}")


def key_from_text(text: str) -> SigningKey:
    """The key a key file's text stands for: 64 hex digits, or SHA-256 of a passphrase.

    Surrounding white space (a final newline) is not part of the passphrase.
    """
    text = text.strip()
    if not text:
        raise ValueError("empty")
    if len(text) == 2 * KEY_LEN:
        try:
            return SigningKey(bytes.fromhex(text))
        except ValueError:
            pass  # 64 characters that are not all hex: a passphrase
    return SigningKey(_sha256(text.encode("utf-8")).digest())


@dataclass(frozen=True)
class LoadedKey:
    """A key read from a file, and what the user should be told about the file."""

    key: SigningKey
    warnings: tuple[str, ...]


def read_key_file(path: str | os.PathLike[str]) -> LoadedKey:
    """Read a signing key file; warn when users other than its owner may read it.

    Raises ``KeyFileError`` (naming the file, never quoting it) when the file
    cannot be read, is not UTF-8 text, or is empty.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
        mode = p.stat().st_mode
    except OSError as exc:
        raise KeyFileError(f"{p}: cannot read the signing key file ({exc.strerror})") from None
    try:
        key = key_from_text(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise KeyFileError(
            f"{p}: not a signing key (64 hex digits or a passphrase, UTF-8 text)"
        ) from None
    warnings: tuple[str, ...] = ()
    if mode & (stat.S_IRGRP | stat.S_IROTH):
        warnings = (f"{p}: the signing key file is readable by other users (chmod 600 it)",)
    return LoadedKey(key, warnings)


def key_option(path: str | None, warn: Callable[[str], None]) -> SigningKey | None:
    """The key of a ``--signing-key-file`` option (None without one); warnings go to ``warn``.

    Raises ``KeyFileError`` as ``read_key_file``, its message starting with the option.
    """
    if path is None:
        return None
    try:
        loaded = read_key_file(path)
    except KeyFileError as exc:
        raise KeyFileError(f"--signing-key-file {exc}") from None
    for warning in loaded.warnings:
        warn(warning)
    return loaded.key


def stamp_of_unix_time(unix_time_s: float) -> int:
    """The signing timestamp (10 us units since 2015-01-01 UTC) of a Unix time, >= 0."""
    stamp = int((unix_time_s - SIGNING_EPOCH_UNIX_S) * STAMP_UNITS_PER_S)
    return min(max(stamp, 0), _STAMP_MAX)


class Verdict(enum.Enum):
    """What ``SigningSession.verify`` made of a frame."""

    SIGNED = "signed"
    """Correctly signed, not a replay: obey it."""
    UNSIGNED = "unsigned"
    """No signature (or MAVLink 1, which cannot carry one)."""
    BAD_SIGNATURE = "bad signature"
    REPLAYED = "replayed"
    """Correctly signed, but its stamp is not new on its stream (or a new stream too old)."""


@dataclass
class SigningCounters:
    """Incoming frames by verdict."""

    signed: int = 0
    unsigned: int = 0
    bad_signature: int = 0
    replayed: int = 0


class SigningSession:
    """Signer and verifier of one endpoint with one key.

    Parameters
    ----------
    key
        The shared secret.
    link_id
        Link id written into every frame this session signs (0..255).
    last_stamp
        The last timestamp signed before (for instance by a previous run);
        every new stamp is above it.
    max_streams
        Streams remembered for replay protection (``MAX_STREAMS``).
    """

    __slots__ = (
        "_secret",
        "_streams",
        "counters",
        "key",
        "last_stamp",
        "link_id",
        "max_streams",
        "newest_stamp",
    )

    def __init__(
        self,
        key: SigningKey,
        *,
        link_id: int = 0,
        last_stamp: int = 0,
        max_streams: int = MAX_STREAMS,
    ) -> None:
        if not 0 <= link_id <= 255:
            raise ValueError(f"link id out of 0..255: {link_id}")
        if max_streams < 1:
            raise ValueError(f"max_streams must be at least 1: {max_streams}")
        self.key = key
        self._secret = key.secret
        self.link_id = link_id
        self.last_stamp = last_stamp
        self.newest_stamp = last_stamp
        """The newest stamp sent or accepted (10 us units)."""
        self.max_streams = max_streams
        self._streams: dict[tuple[int, int, int], int] = {}
        self.counters = SigningCounters()

    def __repr__(self) -> str:
        return f"SigningSession(link_id={self.link_id}, last_stamp={self.last_stamp})"

    @property
    def stream_count(self) -> int:
        return len(self._streams)

    def next_stamp(self, unix_time_s: float | None) -> int:
        """The stamp of the next frame: the wall clock if ahead of the last, else last + 1."""
        stamp = self.last_stamp + 1
        if unix_time_s is not None:
            stamp = max(stamp, stamp_of_unix_time(unix_time_s))
        self.last_stamp = stamp
        if stamp > self.newest_stamp:
            self.newest_stamp = stamp
        return stamp

    def sign(self, frame: bytes, unix_time_s: float | None) -> bytes:
        """``frame`` (MAVLink 2, signed flag set, CRC computed) with its signature block."""
        stamp = self.next_stamp(unix_time_s)
        body = frame + bytes((self.link_id,)) + stamp.to_bytes(6, "little")
        return body + _sha256(self._secret + body).digest()[:6]

    def verify(self, frame: bytes | bytearray) -> Verdict:
        """Judge one whole, CRC-checked incoming frame; counts it in ``counters``."""
        counters = self.counters
        if len(frame) < _MIN_SIGNED_LEN or frame[0] != _STX_V2 or not frame[2] & IFLAG_SIGNED:
            counters.unsigned += 1
            return Verdict.UNSIGNED
        if _sha256(self._secret + frame[:-6]).digest()[:6] != frame[-6:]:
            counters.bad_signature += 1
            return Verdict.BAD_SIGNATURE
        stamp = int.from_bytes(frame[-12:-6], "little")
        stream = (frame[5], frame[6], frame[-13])
        streams = self._streams
        last = streams.get(stream)
        if last is None:
            if stamp + _NEW_STREAM_WINDOW < self.newest_stamp:
                counters.replayed += 1
                return Verdict.REPLAYED
            if len(streams) >= self.max_streams:
                del streams[next(iter(streams))]
        elif stamp <= last:
            counters.replayed += 1
            return Verdict.REPLAYED
        else:
            del streams[stream]  # re-inserted below, as the most recently updated
        streams[stream] = stamp
        if stamp > self.newest_stamp:
            self.newest_stamp = stamp
        counters.signed += 1
        return Verdict.SIGNED
