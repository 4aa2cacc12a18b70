"""Command microservice (https://mavlink.io/en/services/command.html), both twins.

Server (``CommandServer``, on the vehicle): answers every COMMAND_LONG and
COMMAND_INT with exactly one COMMAND_ACK to the sender; unknown commands get
``MAV_RESULT_UNSUPPORTED``, never silence. Built in:

- ``MAV_CMD_REQUEST_MESSAGE`` (param1 = message id): ACK, then the message.
  AUTOPILOT_VERSION is built from ``AutopilotInfo`` (capabilities at least
  MISSION_INT, COMMAND_INT and MAVLINK2); every other message comes from a
  provider the vehicle registers (``provide_message``), e.g. HOME_POSITION.
  A message nobody provides is ``DENIED``; a provider returning None gives
  ``FAILED`` (not available now).
- ``MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES`` (legacy; MAVSDK and MAVProxy send it)
  and ``MAV_CMD_GET_HOME_POSITION`` (legacy): as REQUEST_MESSAGE of
  AUTOPILOT_VERSION / HOME_POSITION.
- ``MAV_CMD_SET_MESSAGE_INTERVAL`` / ``MAV_CMD_GET_MESSAGE_INTERVAL``: fed to
  and read from the ``StreamScheduler`` (no scheduler: UNSUPPORTED).
- ``MAV_CMD_DO_SET_MISSION_CURRENT`` (param1 = sequence number): calls the
  ``set_mission_current`` hook (the mission server provides it; it returns
  True when accepted, False for a bad sequence number -> DENIED). No hook:
  UNSUPPORTED.
- Anything else: a handler registered with ``register_command``, or UNSUPPORTED.

A handler takes a ``CommandRequest`` and ``now_s`` and returns a
``CommandOutcome``, a MAV_RESULT int, or a bool (True ACCEPTED, False DENIED).
Each handled command also raises a ``CommandHandled`` event.

Client (``CommandClient``, on the GCS): sends a command and re-sends it
(COMMAND_LONG with ``confirmation`` counting up) every ``timeout_s`` until the
matching COMMAND_ACK comes or ``retries`` re-sends are spent (then
``CommandResult.TIMEOUT``). ``MAV_RESULT_IN_PROGRESS`` stops the re-sends,
raises ``CommandProgress`` and waits up to ``in_progress_timeout_s`` for the
final ACK. One command per (target, command id) is in flight at a time, as
the protocol requires; more are queued. Each ends in one ``CommandDone``.
A late copy of the COMMAND_ACK that ended one command (the same frame,
``protocol.service.frame_id``) is ignored: it cannot answer the next one.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.service import FrameId, Microservice, frame_id
from protocol.streams import StreamScheduler

m = mavlink

DEFAULT_CAPABILITIES = (
    m.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | m.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | m.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
"""What every vehicle of this project supports. A vehicle with a ``ParamServer``
adds ``protocol.params.PARAM_CAPABILITIES``."""


class CommandResult(enum.IntEnum):
    """MAV_RESULT, plus TIMEOUT when no ACK came at all."""

    ACCEPTED = m.MAV_RESULT_ACCEPTED
    TEMPORARILY_REJECTED = m.MAV_RESULT_TEMPORARILY_REJECTED
    DENIED = m.MAV_RESULT_DENIED
    UNSUPPORTED = m.MAV_RESULT_UNSUPPORTED
    FAILED = m.MAV_RESULT_FAILED
    IN_PROGRESS = m.MAV_RESULT_IN_PROGRESS
    CANCELLED = 6
    COMMAND_LONG_ONLY = m.MAV_RESULT_COMMAND_LONG_ONLY
    COMMAND_INT_ONLY = m.MAV_RESULT_COMMAND_INT_ONLY
    TIMEOUT = -1

    @classmethod
    def from_mav(cls, value: int) -> CommandResult:
        try:
            return cls(value)
        except ValueError:
            return cls.FAILED


@dataclass(frozen=True)
class CommandRequest:
    """A received command. ``params`` are param1..param7; for COMMAND_INT, 5 and 6
    are the integer x/y (degE7 or local) and 7 is z, and ``frame`` is set."""

    command: int
    params: tuple[float, ...]
    source_system: int
    source_component: int
    is_int: bool = False
    frame: int | None = None
    confirmation: int = 0

    def param(self, index: int) -> float:
        """param1..param7 by their 1-based MAVLink number."""
        return self.params[index - 1]


@dataclass(frozen=True)
class CommandOutcome:
    """What a handler answers: the ACK's fields and messages to send after it."""

    result: int
    progress: int = 0
    result_param2: int = 0
    messages: tuple[MAVLinkMessage, ...] = ()


CommandHandler = Callable[[CommandRequest, float], CommandOutcome | int | bool]
MessageProvider = Callable[[CommandRequest, float], MAVLinkMessage | None]
SetMissionCurrentHook = Callable[[int, float], bool]


@dataclass(frozen=True)
class CommandHandled:
    """Server event: a command came and was answered with ``result``."""

    command: int
    result: int
    source_system: int
    source_component: int
    now_s: float


@dataclass(frozen=True)
class AutopilotInfo:
    """Contents of AUTOPILOT_VERSION. ``uid`` should differ per vehicle (the sysid will do)."""

    capabilities: int = DEFAULT_CAPABILITIES
    flight_sw_version: int = (0 << 24) | (1 << 16) | (0 << 8) | m.FIRMWARE_VERSION_TYPE_DEV
    middleware_sw_version: int = 0
    os_sw_version: int = 0
    board_version: int = 0
    vendor_id: int = 0
    product_id: int = 0
    uid: int = 0

    def build(self) -> MAVLinkMessage:
        zeros8 = [0] * 8
        return m.MAVLink_autopilot_version_message(
            self.capabilities, self.flight_sw_version, self.middleware_sw_version,
            self.os_sw_version, self.board_version, zeros8, zeros8, zeros8,
            self.vendor_id, self.product_id, self.uid, [0] * 18,
        )  # fmt: skip


def _as_index(value: float) -> int | None:
    """A float parameter that must hold a non-negative integer (message id, seq)."""
    if not math.isfinite(value) or value < 0 or value != int(value):
        return None
    return int(value)


class CommandServer(Microservice):
    """Answers COMMAND_LONG / COMMAND_INT; see the module docstring."""

    def __init__(
        self,
        autopilot: AutopilotInfo | None = None,
        *,
        streams: StreamScheduler | None = None,
        set_mission_current: SetMissionCurrentHook | None = None,
        providers: Mapping[int, MessageProvider] | None = None,
        handlers: Mapping[int, CommandHandler] | None = None,
    ) -> None:
        super().__init__()
        self.autopilot = autopilot if autopilot is not None else AutopilotInfo()
        self.streams = streams
        self.set_mission_current = set_mission_current
        self._providers: dict[int, MessageProvider] = {
            m.MAVLINK_MSG_ID_AUTOPILOT_VERSION: lambda _req, _now: self.autopilot.build(),
        }
        self._providers.update(providers or {})
        self._commands: dict[int, CommandHandler] = {
            m.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._request_capabilities,
            m.MAV_CMD_GET_HOME_POSITION: self._get_home_position,
            m.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            m.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_message_interval,
            m.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_mission_current,
        }
        self._commands.update(handlers or {})

    def register_command(self, command: int, handler: CommandHandler) -> None:
        """Handle ``command`` with ``handler`` (replaces a built-in one)."""
        self._commands[command] = handler

    def provide_message(self, msg_id: int, provider: MessageProvider) -> None:
        """Answer MAV_CMD_REQUEST_MESSAGE for ``msg_id`` with ``provider(request, now_s)``."""
        self._providers[msg_id] = provider

    # -- packets ---------------------------------------------------------------
    def handle_command_long(self, msg: MAVLinkMessage, now_s: float) -> None:
        req = CommandRequest(
            msg.command,
            (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7),
            msg.get_srcSystem(),
            msg.get_srcComponent(),
            confirmation=msg.confirmation,
        )
        self._answer(req, now_s)

    def handle_command_int(self, msg: MAVLinkMessage, now_s: float) -> None:
        req = CommandRequest(
            msg.command,
            (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z),
            msg.get_srcSystem(),
            msg.get_srcComponent(),
            is_int=True,
            frame=msg.frame,
        )
        self._answer(req, now_s)

    def _answer(self, req: CommandRequest, now_s: float) -> None:
        handler = self._commands.get(req.command)
        if handler is None:
            outcome = CommandOutcome(m.MAV_RESULT_UNSUPPORTED)
        else:
            raw = handler(req, now_s)
            if isinstance(raw, CommandOutcome):
                outcome = raw
            elif isinstance(raw, bool):
                outcome = CommandOutcome(m.MAV_RESULT_ACCEPTED if raw else m.MAV_RESULT_DENIED)
            else:
                outcome = CommandOutcome(int(raw))
        self._send(
            m.MAVLink_command_ack_message(
                req.command, outcome.result, outcome.progress, outcome.result_param2,
                req.source_system, req.source_component,
            )
        )  # fmt: skip
        for out in outcome.messages:
            self._send(out)
        self._emit(
            CommandHandled(
                req.command, outcome.result, req.source_system, req.source_component, now_s
            )
        )

    # -- built-in commands -----------------------------------------------------
    def _provide(self, msg_id: int | None, req: CommandRequest, now_s: float) -> CommandOutcome:
        provider = self._providers.get(msg_id) if msg_id is not None else None
        if provider is None:
            return CommandOutcome(m.MAV_RESULT_DENIED)
        msg = provider(req, now_s)
        if msg is None:
            return CommandOutcome(m.MAV_RESULT_FAILED)
        return CommandOutcome(m.MAV_RESULT_ACCEPTED, messages=(msg,))

    def _request_message(self, req: CommandRequest, now_s: float) -> CommandOutcome:
        return self._provide(_as_index(req.param(1)), req, now_s)

    def _request_capabilities(self, req: CommandRequest, now_s: float) -> CommandOutcome:
        return self._provide(m.MAVLINK_MSG_ID_AUTOPILOT_VERSION, req, now_s)

    def _get_home_position(self, req: CommandRequest, now_s: float) -> CommandOutcome:
        return self._provide(m.MAVLINK_MSG_ID_HOME_POSITION, req, now_s)

    def _set_message_interval(self, req: CommandRequest, now_s: float) -> CommandOutcome:
        if self.streams is None:
            return CommandOutcome(m.MAV_RESULT_UNSUPPORTED)
        msg_id = _as_index(req.param(1))
        if msg_id is None or not self.streams.set_message_interval(msg_id, req.param(2), now_s):
            return CommandOutcome(m.MAV_RESULT_DENIED)
        return CommandOutcome(m.MAV_RESULT_ACCEPTED)

    def _get_message_interval(self, req: CommandRequest, now_s: float) -> CommandOutcome:
        if self.streams is None:
            return CommandOutcome(m.MAV_RESULT_UNSUPPORTED)
        msg_id = _as_index(req.param(1))
        if msg_id is None or msg_id > 0xFFFF:
            return CommandOutcome(m.MAV_RESULT_DENIED)
        reply = m.MAVLink_message_interval_message(msg_id, self.streams.interval_us(msg_id))
        return CommandOutcome(m.MAV_RESULT_ACCEPTED, messages=(reply,))

    def _set_mission_current(self, req: CommandRequest, now_s: float) -> CommandOutcome:
        if self.set_mission_current is None:
            return CommandOutcome(m.MAV_RESULT_UNSUPPORTED)
        seq = _as_index(req.param(1))
        if seq is None or not self.set_mission_current(seq, now_s):
            return CommandOutcome(m.MAV_RESULT_DENIED)
        return CommandOutcome(m.MAV_RESULT_ACCEPTED)


# -- client ----------------------------------------------------------------------

DEFAULT_COMMAND_TIMEOUT_S = 1.0
DEFAULT_COMMAND_RETRIES = 3
DEFAULT_IN_PROGRESS_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class CommandDone:
    """Client event: the command ``token`` ended with ``result`` (TIMEOUT: no ACK)."""

    token: int
    target_system: int
    target_component: int
    command: int
    result: CommandResult
    progress: int
    result_param2: int
    attempts: int
    now_s: float

    @property
    def accepted(self) -> bool:
        return self.result is CommandResult.ACCEPTED


@dataclass(frozen=True)
class CommandProgress:
    """Client event: the vehicle answered IN_PROGRESS (``progress`` 0..100, 255 unknown)."""

    token: int
    target_system: int
    command: int
    progress: int
    now_s: float


@dataclass
class _Pending:
    token: int
    target_system: int
    target_component: int
    command: int
    params: tuple[float, ...]
    is_int: bool
    frame: int
    x: int
    y: int
    attempts: int = 0
    deadline_s: float = 0.0
    in_progress: bool = False
    started: bool = False
    queued: deque[_Pending] = field(default_factory=deque)


class CommandClient(Microservice):
    """Sends commands until acknowledged; see the module docstring."""

    def __init__(
        self,
        *,
        timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S,
        retries: int = DEFAULT_COMMAND_RETRIES,
        in_progress_timeout_s: float = DEFAULT_IN_PROGRESS_TIMEOUT_S,
    ) -> None:
        super().__init__()
        self.timeout_s = timeout_s
        self.retries = retries
        self.in_progress_timeout_s = in_progress_timeout_s
        self._next_token = 1
        self._active: dict[tuple[int, int, int], _Pending] = {}
        self.results: dict[int, CommandDone] = {}
        # Per (target, command): the COMMAND_ACK frame that ended the last command, and
        # until when a late copy of it may come.
        self._ended_by: dict[tuple[int, int, int], tuple[FrameId, float]] = {}

    def pending(self) -> int:
        """Commands in flight or queued."""
        return sum(1 + len(p.queued) for p in self._active.values())

    def send_long(
        self,
        target_system: int,
        target_component: int,
        command: int,
        params: Sequence[float] = (),
        *,
        now_s: float,
    ) -> int:
        """Send COMMAND_LONG (params: param1.. up to 7, rest 0); returns a token."""
        return self._submit(target_system, target_component, command, params, False, 0, 0, 0, now_s)

    def send_int(
        self,
        target_system: int,
        target_component: int,
        command: int,
        params: Sequence[float] = (),
        *,
        x: int = 0,
        y: int = 0,
        z: float = 0.0,
        frame: int = m.MAV_FRAME_GLOBAL,
        now_s: float,
    ) -> int:
        """Send COMMAND_INT (params: param1..param4; x/y integers, z float); returns a token."""
        p = [*list(params)[:4], *[0.0] * (4 - min(len(params), 4))]
        return self._submit(
            target_system, target_component, command, (*p, float(x), float(y), z), True,
            frame, x, y, now_s,
        )  # fmt: skip

    def _submit(
        self, ts: int, tc: int, command: int, params: Sequence[float], is_int: bool,
        frame: int, x: int, y: int, now_s: float,
    ) -> int:  # fmt: skip
        if len(params) > 7:
            raise ValueError(f"at most 7 params, got {len(params)}")
        full = tuple(float(v) for v in params) + (0.0,) * (7 - len(params))
        token = self._next_token
        self._next_token += 1
        p = _Pending(token, ts, tc, command, full, is_int, frame, x, y)
        key = (ts, tc, command)
        active = self._active.get(key)
        if active is None:
            self._active[key] = p
            self._transmit(p, now_s)
        else:
            active.queued.append(p)
        return token

    def _transmit(self, p: _Pending, now_s: float) -> None:
        p.started = True
        if p.is_int:
            prm = p.params
            msg: MAVLinkMessage = m.MAVLink_command_int_message(
                p.target_system, p.target_component, p.frame, p.command, 0, 0,
                prm[0], prm[1], prm[2], prm[3], p.x, p.y, prm[6],
            )  # fmt: skip
        else:
            msg = m.MAVLink_command_long_message(
                p.target_system, p.target_component, p.command, min(p.attempts, 255), *p.params
            )
        p.attempts += 1
        p.deadline_s = now_s + self.timeout_s
        self._send(msg)

    def _finish(
        self, key: tuple[int, int, int], p: _Pending, result: CommandResult,
        progress: int, param2: int, now_s: float,
    ) -> None:  # fmt: skip
        done = CommandDone(
            p.token, p.target_system, p.target_component, p.command, result, progress, param2,
            p.attempts, now_s,
        )  # fmt: skip
        self.results[p.token] = done
        self._emit(done)
        if p.queued:
            nxt = p.queued.popleft()
            nxt.queued = p.queued
            self._active[key] = nxt
            self._transmit(nxt, now_s)
        else:
            del self._active[key]

    def handle_command_ack(self, msg: MAVLinkMessage, now_s: float) -> None:
        src_sys, src_comp = msg.get_srcSystem(), msg.get_srcComponent()
        for key, p in list(self._active.items()):
            if p.command != msg.command or p.target_system != src_sys:
                continue
            if p.target_component not in (0, src_comp):
                continue
            ack_id = frame_id(msg)
            ended = self._ended_by.get(key)
            if ended is not None and ack_id == ended[0] and now_s <= ended[1]:
                return  # a late copy of the ACK that ended the previous command
            result = CommandResult.from_mav(msg.result)
            if result is CommandResult.IN_PROGRESS:
                p.in_progress = True
                p.deadline_s = now_s + self.in_progress_timeout_s
                self._emit(
                    CommandProgress(p.token, p.target_system, p.command, msg.progress, now_s)
                )
            else:
                if ack_id is not None:
                    self._ended_by[key] = (ack_id, now_s + self.timeout_s)
                self._finish(key, p, result, msg.progress, msg.result_param2, now_s)
            return

    def get_timer(self) -> float | None:
        if not self._active:
            return None
        return min(p.deadline_s for p in self._active.values())

    def handle_timer(self, now_s: float) -> None:
        for key, p in list(self._active.items()):
            if p.deadline_s > now_s:
                continue
            if p.in_progress or p.attempts > self.retries:
                self._finish(key, p, CommandResult.TIMEOUT, 0, 0, now_s)
            else:
                self._transmit(p, now_s)
