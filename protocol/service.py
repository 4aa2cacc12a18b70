"""Base of every sans-I/O MAVLink microservice.

A microservice is a state machine in the style of aioquic's connection: the
caller feeds it decoded messages and the current time, asks it when it next
wants to be woken, and drains the messages it wants sent and the typed
events it raised. It owns no socket and reads no clock, so the same code
runs over UDP and in lockstep.

Handlers are named after the packet they handle, as in ArduPilot's
``MissionItemProtocol``: a ``MISSION_COUNT`` goes to ``handle_mission_count``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from protocol.dialect_module import MAVLinkMessage, mavlink

Handler = Callable[[MAVLinkMessage, float], None]
FrameId = tuple[int, int, int, int]
"""A received frame: (source system, source component, sequence number, CRC)."""


def frame_id(msg: MAVLinkMessage) -> FrameId | None:
    """The frame a decoded message came in (None for one never on the wire).

    A link duplicate delivered later, behind other frames, has the same id: a
    client that remembers the id of the ACK that ended its last operation (for
    as long as a late copy can come: its own timeout, far less than the 256
    frames a sequence number takes to come round) does not take a late copy
    of it for the answer to the next one.
    """
    crc = msg._crc
    if crc is None:
        return None
    header = msg._header
    return (header.srcSystem, header.srcComponent, header.seq, crc)


class Microservice:
    """Outbox, event queue and per-message-type dispatch shared by all services."""

    def __init__(self) -> None:
        self._outbox: list[MAVLinkMessage] = []
        self._events: list[Any] = []
        self._handlers: dict[str, Handler | None] = {}

    # -- inputs ---------------------------------------------------------------
    def handle_message(self, msg: MAVLinkMessage, now_s: float) -> None:
        """Feed one decoded message received at ``now_s`` (seconds)."""
        kind = msg.get_type()
        try:
            handler = self._handlers[kind]
        except KeyError:
            handler = getattr(self, "handle_" + kind.lower(), None)
            self._handlers[kind] = handler
        if handler is not None:
            handler(msg, now_s)

    def handle_timer(self, now_s: float) -> None:
        """Wake the service at or after the deadline it asked for."""

    def get_timer(self) -> float | None:
        """The next time (seconds) the service wants ``handle_timer``, or None."""
        return None

    # -- outputs --------------------------------------------------------------
    def take_messages(self) -> list[MAVLinkMessage]:
        """Drain the messages the service wants sent, oldest first."""
        out, self._outbox = self._outbox, []
        return out

    @property
    def has_events(self) -> bool:
        """Whether ``take_events`` would return anything (cheap: no list is built)."""
        return bool(self._events)

    def take_events(self) -> list[Any]:
        """Drain the typed events the service raised, oldest first."""
        out, self._events = self._events, []
        return out

    def _send(self, msg: MAVLinkMessage) -> None:
        self._outbox.append(msg)

    def _send_text(self, text: str, severity: int = mavlink.MAV_SEVERITY_WARNING) -> None:
        """Tell the operator: STATUSTEXT (ASCII, cut to the field's 50 characters)."""
        data = text.encode("ascii", "replace")[:50]
        self._send(mavlink.MAVLink_statustext_message(severity, data, 0, 0))

    def _emit(self, event: Any) -> None:
        self._events.append(event)
