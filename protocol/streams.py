"""Telemetry stream scheduler: which message is due when, per message id.

The vehicle says which messages it can build and at which default rates
(``defaults_hz``: message id -> Hz; 0 means "available, off by default").
Rates then change by:

- ``MAV_CMD_SET_MESSAGE_INTERVAL`` (the ``CommandServer`` calls
  ``set_message_interval``): ``interval_us`` > 0 sets the interval, -1
  disables the message, 0 restores its default rate;
- the legacy ``REQUEST_DATA_STREAM`` that MAVProxy sends (``handle_request_data_stream``):
  every message of the requested ``MAV_DATA_STREAM_*`` group that the vehicle
  offers is set to ``req_message_rate`` Hz (``start_stop`` = 0 or a rate of 0
  stops them). The groups follow ArduPilot's assignment, see ``DATA_STREAM_GROUPS``.
  The project's own messages (PRIMARY_SENSOR, PROXIMITY_STATE) are in no group,
  on purpose: a generic tool asking for "all streams at 4 Hz" must not slow
  the search's sensor feed; only SET_MESSAGE_INTERVAL changes them.

Every rate is capped at ``max_rate_hz`` (``MAX_RATE_HZ``, 50 Hz, by default):
a faster request is served at the cap, as ArduPilot caps a stream at its
scheduler's rate and PX4 at its link's; a 1 us interval would otherwise send
a message every microsecond to every peer. MESSAGE_INTERVAL's ``interval_us``
is an int32: an interval over 2147 s reads as 2147483647 us.

The scheduler tells the caller what is due (``due(now_s)``) and when it next
wants waking (``get_timer()``). Hosted in a ``Node``, its ``handle_timer``
either builds and sends the due messages itself through a ``build``
callback (message id and time to a message, or None to skip), or, without
one, raises a ``StreamsDue`` event for the owner to act on.

Falling behind: ``due(now_s)`` with a ``now_s`` more than one interval past
a stream's next time yields that stream once and restarts its schedule at
``now_s`` (no catch-up burst after a stall). A host that wants every
message of the rate in spite of waking late (a fleet under speedup) serves
the node at each deadline in turn, ``get_timer()`` then ``handle_timer`` at
that time, and bounds how far back it goes (``EndpointGroup`` in
``protocol.links.udp``): each message then carries its scheduled time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.service import Microservice

m = mavlink

MAX_RATE_HZ = 50.0
"""The fastest a stream may run unless the scheduler is given another cap."""
_INT32_MAX = 2**31 - 1

DATA_STREAM_GROUPS: dict[int, tuple[int, ...]] = {
    m.MAV_DATA_STREAM_RAW_SENSORS: (
        m.MAVLINK_MSG_ID_RAW_IMU,
        m.MAVLINK_MSG_ID_SCALED_IMU,
        m.MAVLINK_MSG_ID_SCALED_PRESSURE,
    ),
    m.MAV_DATA_STREAM_EXTENDED_STATUS: (
        m.MAVLINK_MSG_ID_SYS_STATUS,
        m.MAVLINK_MSG_ID_POWER_STATUS,
        m.MAVLINK_MSG_ID_MISSION_CURRENT,
        m.MAVLINK_MSG_ID_GPS_RAW_INT,
        m.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
    ),
    m.MAV_DATA_STREAM_RC_CHANNELS: (
        m.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
        m.MAVLINK_MSG_ID_RC_CHANNELS,
    ),
    m.MAV_DATA_STREAM_RAW_CONTROLLER: (m.MAVLINK_MSG_ID_ATTITUDE_TARGET,),
    m.MAV_DATA_STREAM_POSITION: (
        m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        m.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    ),
    m.MAV_DATA_STREAM_EXTRA1: (m.MAVLINK_MSG_ID_ATTITUDE,),
    m.MAV_DATA_STREAM_EXTRA2: (m.MAVLINK_MSG_ID_VFR_HUD,),
    m.MAV_DATA_STREAM_EXTRA3: (
        m.MAVLINK_MSG_ID_SYSTEM_TIME,
        m.MAVLINK_MSG_ID_DISTANCE_SENSOR,
        m.MAVLINK_MSG_ID_BATTERY_STATUS,
    ),
}
"""Legacy MAV_DATA_STREAM_* group -> message ids (ArduPilot's assignment, trimmed).
MAV_DATA_STREAM_ALL (0) means every group."""


@dataclass(frozen=True)
class StreamsDue:
    """Raised by ``handle_timer`` when no ``build`` callback is given: build these now."""

    msg_ids: tuple[int, ...]
    now_s: float


@dataclass
class _Stream:
    default_hz: float
    interval_s: float | None  # None: off
    next_s: float


def _interval(rate_hz: float) -> float | None:
    return 1.0 / rate_hz if rate_hz > 0 and math.isfinite(rate_hz) else None


class StreamScheduler(Microservice):
    """Per-message-id rates with caller-given defaults; see the module docstring."""

    def __init__(
        self,
        defaults_hz: Mapping[int, float],
        build: Callable[[int, float], MAVLinkMessage | None] | None = None,
        *,
        start_s: float = 0.0,
        phase: float = 0.0,
        max_rate_hz: float = MAX_RATE_HZ,
    ) -> None:
        """``phase`` (0..1): each stream's first message comes that fraction of its own
        interval after ``start_s``; many vehicles given different phases spread their
        telemetry over the period instead of all sending at once. ``max_rate_hz``:
        the cap on every rate (Hz, finite)."""
        super().__init__()
        if not (0 < max_rate_hz < math.inf):
            raise ValueError(f"max_rate_hz must be positive and finite, got {max_rate_hz}")
        self.build = build
        self.max_rate_hz = max_rate_hz
        self._min_interval_s = 1.0 / max_rate_hz
        self._streams: dict[int, _Stream] = {}
        for msg_id, hz in defaults_hz.items():
            if hz > max_rate_hz:
                raise ValueError(f"default rate {hz} Hz of {msg_id} above {max_rate_hz} Hz")
            interval = _interval(float(hz))
            first_s = start_s + phase * interval if interval is not None else start_s
            self._streams[int(msg_id)] = _Stream(float(hz), interval, first_s)
        self._next_due_s = self._earliest()

    # -- queries ----------------------------------------------------------------
    def offers(self, msg_id: int) -> bool:
        """Whether the vehicle can build (and so stream) this message id."""
        return msg_id in self._streams

    def rate_hz(self, msg_id: int) -> float:
        """Current rate of ``msg_id`` (0 when off or not offered)."""
        s = self._streams.get(msg_id)
        if s is None or s.interval_s is None:
            return 0.0
        return 1.0 / s.interval_s

    def interval_us(self, msg_id: int) -> int:
        """MESSAGE_INTERVAL convention: interval in us, -1 when off, 0 when not offered.

        Always an int32: a running stream reads 1..2147483647 us (saturated).
        """
        s = self._streams.get(msg_id)
        if s is None:
            return 0
        if s.interval_s is None:
            return -1
        return min(_INT32_MAX, max(1, round(s.interval_s * 1e6)))

    def rates_hz(self) -> dict[int, float]:
        return {msg_id: self.rate_hz(msg_id) for msg_id in self._streams}

    # -- changes ----------------------------------------------------------------
    def set_rate_hz(self, msg_id: int, rate_hz: float, now_s: float) -> bool:
        """Set the rate (0 stops it; capped at ``max_rate_hz``); False if not offered."""
        s = self._streams.get(msg_id)
        if s is None or not (rate_hz >= 0 and math.isfinite(rate_hz)):
            return False
        s.interval_s = _interval(min(rate_hz, self.max_rate_hz))
        s.next_s = now_s
        self._next_due_s = self._earliest()
        return True

    def set_message_interval(self, msg_id: int, interval_us: float, now_s: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics; False if not offered or the interval is invalid.

        An interval shorter than ``1 / max_rate_hz`` is served at the cap.
        """
        s = self._streams.get(msg_id)
        if s is None or not math.isfinite(interval_us):
            return False
        if interval_us == -1:
            s.interval_s = None
        elif interval_us == 0:
            s.interval_s = _interval(s.default_hz)
        elif interval_us > 0:
            s.interval_s = max(interval_us * 1e-6, self._min_interval_s)
        else:
            return False
        s.next_s = now_s
        self._next_due_s = self._earliest()
        return True

    def handle_request_data_stream(self, msg: MAVLinkMessage, now_s: float) -> None:
        stream_id = msg.req_stream_id
        if stream_id == m.MAV_DATA_STREAM_ALL:
            ids = [i for group in DATA_STREAM_GROUPS.values() for i in group]
        else:
            ids = list(DATA_STREAM_GROUPS.get(stream_id, ()))
        rate = float(msg.req_message_rate) if msg.start_stop else 0.0
        for msg_id in ids:
            if msg_id in self._streams:
                self.set_rate_hz(msg_id, rate, now_s)

    # -- scheduling -------------------------------------------------------------
    def due(self, now_s: float) -> list[int]:
        """Message ids due at ``now_s``, in id order; advances their schedules."""
        nxt = self._next_due_s
        if nxt is None or nxt > now_s:
            return []
        out: list[int] = []
        for msg_id, s in self._streams.items():
            if s.interval_s is not None and s.next_s <= now_s:
                out.append(msg_id)
                s.next_s += s.interval_s
                if s.next_s <= now_s:  # no catch-up burst after a stall
                    s.next_s = now_s + s.interval_s
        out.sort()
        self._next_due_s = self._earliest()
        return out

    def _earliest(self) -> float | None:
        best: float | None = None
        for s in self._streams.values():
            if s.interval_s is not None and (best is None or s.next_s < best):
                best = s.next_s
        return best

    def get_timer(self) -> float | None:
        return self._next_due_s

    def handle_timer(self, now_s: float) -> None:
        ids = self.due(now_s)
        if not ids:
            return
        if self.build is None:
            self._emit(StreamsDue(tuple(ids), now_s))
            return
        for msg_id in ids:
            msg = self.build(msg_id, now_s)
            if msg is not None:
                self._send(msg)
