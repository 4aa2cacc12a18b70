"""Mission transfer, GCS side: the client of https://mavlink.io/en/services/mission.html.

A pure state machine (see :mod:`protocol.service`) built for one target
vehicle (``target_system``, ``target_component``); it ignores everything
from other systems and, when it knows its own ids, everything addressed to
someone else. Work is queued and done one operation at a time, as MAVSDK's
``MavlinkMissionTransferClient`` does:

- :meth:`MissionClient.upload` sends ``MISSION_COUNT`` and answers each
  ``MISSION_REQUEST_INT`` (or legacy ``MISSION_REQUEST``) with the item as
  ``MISSION_ITEM_INT``, until the vehicle's ``MISSION_ACK``. An empty list
  uploads ``MISSION_COUNT`` 0, which clears the mission.
- :meth:`MissionClient.download` sends ``MISSION_REQUEST_LIST``, requests
  each item in order, and ends with ``MISSION_ACK`` ACCEPTED.
- :meth:`MissionClient.clear` sends ``MISSION_CLEAR_ALL`` and waits for the ACK.
- :meth:`MissionClient.set_current` sends ``MISSION_SET_CURRENT`` and waits
  for a ``MISSION_CURRENT`` that reports the item.
- :meth:`MissionClient.cancel` ends the operation in progress; an upload or
  download is told ``MISSION_ACK`` OPERATION_CANCELLED.

Every operation ends with exactly one :class:`TransferDone` event carrying a
:class:`MissionResult`. Timeouts are the protocol's defaults: ``timeout_s``
1.5 s for a count, list, clear, set-current or final ACK, ``item_timeout_s``
0.25 s for an item requested during download, and ``retries`` 5 re-sends of
the same message after the first before giving up with TIMEOUT. Once a round
trip to the vehicle has been measured (on a message sent once), the wait for
an answer is the retransmission timeout of :mod:`protocol.rtt` instead
(about the round trip plus four times its variation, at least 0.2 s, at most
the protocol's timeout, doubled on each re-send): over a fast link that
loses datagrams, a lost COUNT or final ACK costs a few round trips, not
1.5 s each (``rtt``; measured in the station's clock). A vehicle
that requests the same item again is served again, and each such re-request
counts as a retry of that item, as in MAVSDK. An item sent three times with
no answer at all starts the upload again from ``MISSION_COUNT`` (twice at
most, the retries still counted): a vehicle that gave the upload up, its
``MISSION_ACK`` CANCELLED lost, ignores items, and the client spent its
whole budget on them. Duplicated and stale messages
are ignored: a ``MISSION_ACK`` ACCEPTED where none can be due (an upload
before its last item was sent, a download), and a late copy of the ACK that
ended the previous operation (the same frame: ``protocol.service.frame_id``),
which would otherwise end the next one. A NACK ends the operation with the
matching result (the raw ``MAV_MISSION_RESULT`` is kept in
``TransferDone.mav_result``).

The client also reports the vehicle's ``MISSION_CURRENT`` (as
:class:`CurrentReported`) and ``MISSION_ITEM_REACHED`` (as :class:`ItemReached`).
"""

from __future__ import annotations

import enum
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.mission_items import MissionItem
from protocol.rtt import RetransmitTimeout
from protocol.service import FrameId, Microservice, frame_id

MISSION = mavlink.MAV_MISSION_TYPE_MISSION

DEFAULT_TIMEOUT_S = 1.5
DEFAULT_ITEM_TIMEOUT_S = 0.25
DEFAULT_RETRIES = 5
#: An upload whose last item was re-sent this many times with no answer starts again from
#: MISSION_COUNT (at most MAX_RESTARTS times), within the same retry budget.
RESTART_AFTER_RESENDS = 2
MAX_RESTARTS = 2


class MissionResult(enum.Enum):
    """How a mission operation ended."""

    SUCCESS = "success"
    TIMEOUT = "timeout"
    """No answer after the retries."""
    PROTOCOL_ERROR = "protocol_error"
    """The vehicle broke the protocol (early ACK) or NACKed with MAV_MISSION_ERROR."""
    DENIED = "denied"
    """The vehicle is busy with another GCS's upload, or refuses."""
    NO_SPACE = "no_space"
    """The mission has more items than the vehicle can hold."""
    UNSUPPORTED = "unsupported"
    """The vehicle does not support the mission type or a command."""
    UNSUPPORTED_FRAME = "unsupported_frame"
    INVALID_PARAM = "invalid_param"
    """An item has a parameter the vehicle rejects (MAV_MISSION_INVALID_PARAMn / INVALID)."""
    INVALID_SEQUENCE = "invalid_sequence"
    """Items not numbered 0..n-1, or the vehicle NACKed a sequence number."""
    CANCELLED = "cancelled"
    """Cancelled here, or by the vehicle (MAV_MISSION_OPERATION_CANCELLED)."""
    CURRENT_INVALID = "current_invalid"
    """Not exactly one item flagged current, or set_current to an item that does not exist."""
    MISSION_TYPE_NOT_CONSISTENT = "mission_type_not_consistent"
    """Items of another mission_type than the operation's."""

    @classmethod
    def from_mav(cls, mav_mission_result: int) -> MissionResult:
        """The result for a MAV_MISSION_RESULT in a MISSION_ACK."""
        return _FROM_MAV.get(mav_mission_result, cls.PROTOCOL_ERROR)


_FROM_MAV: dict[int, MissionResult] = {
    mavlink.MAV_MISSION_ACCEPTED: MissionResult.SUCCESS,
    mavlink.MAV_MISSION_ERROR: MissionResult.PROTOCOL_ERROR,
    mavlink.MAV_MISSION_UNSUPPORTED_FRAME: MissionResult.UNSUPPORTED_FRAME,
    mavlink.MAV_MISSION_UNSUPPORTED: MissionResult.UNSUPPORTED,
    mavlink.MAV_MISSION_NO_SPACE: MissionResult.NO_SPACE,
    mavlink.MAV_MISSION_INVALID: MissionResult.INVALID_PARAM,
    mavlink.MAV_MISSION_INVALID_PARAM1: MissionResult.INVALID_PARAM,
    mavlink.MAV_MISSION_INVALID_PARAM2: MissionResult.INVALID_PARAM,
    mavlink.MAV_MISSION_INVALID_PARAM3: MissionResult.INVALID_PARAM,
    mavlink.MAV_MISSION_INVALID_PARAM4: MissionResult.INVALID_PARAM,
    mavlink.MAV_MISSION_INVALID_PARAM5_X: MissionResult.INVALID_PARAM,
    mavlink.MAV_MISSION_INVALID_PARAM6_Y: MissionResult.INVALID_PARAM,
    mavlink.MAV_MISSION_INVALID_PARAM7: MissionResult.INVALID_PARAM,
    mavlink.MAV_MISSION_INVALID_SEQUENCE: MissionResult.INVALID_SEQUENCE,
    mavlink.MAV_MISSION_DENIED: MissionResult.DENIED,
    mavlink.MAV_MISSION_OPERATION_CANCELLED: MissionResult.CANCELLED,
}


class Operation(enum.Enum):
    UPLOAD = "upload"
    DOWNLOAD = "download"
    CLEAR = "clear"
    SET_CURRENT = "set_current"


# -- events ---------------------------------------------------------------------------
@dataclass(frozen=True)
class TransferDone:
    """Operation ``token`` ended with ``result``.

    ``items``: for a download the items received (complete only on SUCCESS),
    for an upload the items sent. ``mav_result``: the MAV_MISSION_RESULT of
    the vehicle's MISSION_ACK, if one ended the operation. ``resends``: how
    many messages this operation sent again.
    """

    token: int
    operation: Operation
    result: MissionResult
    items: tuple[MissionItem, ...] = ()
    mav_result: int | None = None
    resends: int = 0

    @property
    def ok(self) -> bool:
        return self.result is MissionResult.SUCCESS


@dataclass(frozen=True)
class TransferProgress:
    """Operation ``token`` has moved ``done`` of ``total`` items."""

    token: int
    operation: Operation
    done: int
    total: int


@dataclass(frozen=True)
class CurrentReported:
    """The vehicle's MISSION_CURRENT: it flies toward item ``seq`` of ``total``."""

    seq: int
    total: int
    mission_state: int


@dataclass(frozen=True)
class ItemReached:
    """The vehicle's MISSION_ITEM_REACHED for item ``seq``."""

    seq: int


class _Step(enum.Enum):
    SEND_COUNT = 1
    SEND_ITEMS = 2
    REQUEST_LIST = 3
    REQUEST_ITEMS = 4
    WAIT_ACK = 5
    WAIT_CURRENT = 6


@dataclass
class _Op:
    token: int
    operation: Operation
    mission_type: int = MISSION
    items: tuple[MissionItem, ...] = ()
    seq: int = 0  # set_current target
    step: _Step = _Step.SEND_COUNT
    next_seq: int = 0  # upload: items sent so far; download: items received
    expected: int = 0  # download: count announced by the vehicle
    attempts: int = 0  # sends of the message now awaiting an answer
    deadline_s: float | None = None
    #: When the message awaiting an answer was sent, if sent once (Karn: else None).
    sent_once_s: float | None = None
    received: list[MissionItem] = field(default_factory=list)
    resends: int = 0
    restarts: int = 0  # upload: times started again from the count


class MissionClient(Microservice):
    """The GCS's mission client for one vehicle.

    ``own_system_id``/``own_component_id``: this GCS's ids, used to drop
    messages the vehicle addressed to another GCS (None: accept any).
    """

    def __init__(
        self,
        target_system: int,
        target_component: int = mavlink.MAV_COMP_ID_AUTOPILOT1,
        *,
        own_system_id: int | None = None,
        own_component_id: int | None = None,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        item_timeout_s: float = DEFAULT_ITEM_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
    ) -> None:
        super().__init__()
        self.target_system = target_system
        self.target_component = target_component
        self.own_system_id = own_system_id
        self.own_component_id = own_component_id
        self.timeout_s = timeout_s
        self.item_timeout_s = item_timeout_s
        self.retries = retries
        self._active: _Op | None = None
        self._queue: deque[_Op] = deque()
        self._tokens = 0
        #: Last MISSION_CURRENT from the vehicle (seq, total), or None.
        self.current: int | None = None
        self.total: int | None = None
        #: Item count of the last mission uploaded or downloaded successfully.
        self.known_count: int | None = None
        # The MISSION_ACK that ended the last operation, and until when a copy may come.
        self._ended_by: tuple[FrameId, float] | None = None
        #: Round trips to the vehicle, and the wait for an answer they give.
        self.rtt = RetransmitTimeout(max_s=timeout_s)

    # -- work ---------------------------------------------------------------------
    @property
    def busy(self) -> bool:
        """True while an operation is in progress or queued."""
        return self._active is not None or bool(self._queue)

    @property
    def active_token(self) -> int | None:
        """The token of the operation in progress, or None."""
        return None if self._active is None else self._active.token

    def upload(
        self, items: Sequence[MissionItem], now_s: float, *, mission_type: int = MISSION
    ) -> int:
        """Queue an upload of ``items``; returns the token its TransferDone will carry."""
        return self._submit(
            _Op(self._token(), Operation.UPLOAD, mission_type, items=tuple(items)), now_s
        )

    def download(self, now_s: float, *, mission_type: int = MISSION) -> int:
        """Queue a download; its TransferDone carries the items."""
        return self._submit(
            _Op(self._token(), Operation.DOWNLOAD, mission_type, step=_Step.REQUEST_LIST), now_s
        )

    def clear(self, now_s: float, *, mission_type: int = MISSION) -> int:
        """Queue a MISSION_CLEAR_ALL."""
        return self._submit(
            _Op(self._token(), Operation.CLEAR, mission_type, step=_Step.WAIT_ACK), now_s
        )

    def set_current(self, seq: int, now_s: float) -> int:
        """Queue a MISSION_SET_CURRENT to item ``seq``."""
        return self._submit(
            _Op(self._token(), Operation.SET_CURRENT, seq=seq, step=_Step.WAIT_CURRENT), now_s
        )

    def cancel(self, now_s: float, token: int | None = None) -> bool:
        """Cancel operation ``token`` (default: the one in progress). False if none matched."""
        op = self._active
        if op is not None and token in (None, op.token):
            if op.operation in (Operation.UPLOAD, Operation.DOWNLOAD):
                self._send_ack(mavlink.MAV_MISSION_OPERATION_CANCELLED, op.mission_type)
            self._finish(op, MissionResult.CANCELLED, now_s)
            return True
        for queued in self._queue:
            if queued.token == token:
                self._queue.remove(queued)
                self._emit(TransferDone(queued.token, queued.operation, MissionResult.CANCELLED))
                return True
        return False

    # -- timer ---------------------------------------------------------------------
    def get_timer(self) -> float | None:
        return self._active.deadline_s if self._active is not None else None

    def handle_timer(self, now_s: float) -> None:
        op = self._active
        if op is None or op.deadline_s is None or now_s < op.deadline_s:
            return
        if op.attempts > self.retries:
            if op.operation is Operation.UPLOAD and op.step is _Step.SEND_ITEMS:
                # Tell the vehicle, so it drops the upload now rather than at its timeout.
                self._send_ack(mavlink.MAV_MISSION_OPERATION_CANCELLED, op.mission_type)
            self._finish(op, MissionResult.TIMEOUT, now_s)
            return
        op.resends += 1
        if op.step is _Step.SEND_COUNT:
            self._send_count(op, now_s)
        elif op.step is _Step.SEND_ITEMS and (
            op.attempts <= RESTART_AFTER_RESENDS or op.restarts >= MAX_RESTARTS
        ):
            # The vehicle drives the upload; re-sending our last item makes it
            # ask again (or ACK again, if its ACK for the last item was lost).
            self._send_item(op, op.next_seq - 1, now_s)
        elif op.step is _Step.SEND_ITEMS:
            # Still no answer: the vehicle may have given the upload up (its
            # CANCELLED lost), and then ignores items. Start again from the count.
            op.restarts += 1
            op.step, op.next_seq = _Step.SEND_COUNT, 0
            self._send_count(op, now_s)
        elif op.step is _Step.REQUEST_LIST:
            self._send_request_list(op, now_s)
        elif op.step is _Step.REQUEST_ITEMS:
            self._send_request(op, now_s)
        elif op.step is _Step.WAIT_ACK:
            self._send_clear(op, now_s)
        else:
            self._send_set_current(op, now_s)

    # -- packets -------------------------------------------------------------------
    def handle_mission_request_int(self, msg: MAVLinkMessage, now_s: float) -> None:
        if self._from_target(msg):
            self._on_request(msg, now_s)

    def handle_mission_request(self, msg: MAVLinkMessage, now_s: float) -> None:
        """Legacy request: served with MISSION_ITEM_INT like MISSION_REQUEST_INT."""
        if self._from_target(msg):
            self._on_request(msg, now_s)

    def _on_request(self, msg: MAVLinkMessage, now_s: float) -> None:
        op = self._active
        if op is None or op.operation is not Operation.UPLOAD:
            return
        if op.step not in (_Step.SEND_COUNT, _Step.SEND_ITEMS):
            return
        if _mission_type(msg) != op.mission_type:
            return
        seq = int(msg.seq)
        if seq >= len(op.items) or seq > op.next_seq:
            return  # nothing we have, or ahead of what we sent: stale or bogus
        if seq == op.next_seq:
            self._measured(op, now_s)  # the vehicle has what we sent last
            op.attempts = 0  # a new item: its retries start now
        elif op.attempts > self.retries:
            self._send_ack(mavlink.MAV_MISSION_OPERATION_CANCELLED, op.mission_type)
            self._finish(op, MissionResult.TIMEOUT, now_s)
            return
        else:
            op.resends += 1
        op.step = _Step.SEND_ITEMS
        self._send_item(op, seq, now_s)
        self._emit(TransferProgress(op.token, op.operation, op.next_seq, len(op.items)))

    def handle_mission_ack(self, msg: MAVLinkMessage, now_s: float) -> None:
        if not self._from_target(msg):
            return
        op = self._active
        if op is None or op.operation is Operation.SET_CURRENT:
            return
        code = int(msg.type)
        mission_type = _mission_type(msg)
        if mission_type != op.mission_type and not (
            op.operation is Operation.CLEAR and mission_type == mavlink.MAV_MISSION_TYPE_ALL
        ):
            return
        ack_id = frame_id(msg)
        ended = self._ended_by
        if ended is not None and ack_id == ended[0] and now_s <= ended[1]:
            return  # a late copy of the ACK that ended the previous operation
        accepted = code == mavlink.MAV_MISSION_ACCEPTED
        if accepted and (
            op.operation is Operation.DOWNLOAD
            or (op.operation is Operation.UPLOAD and op.next_seq < len(op.items))
        ):
            return  # no ACCEPTED can be due yet: a stale or duplicated one
        self._ended_by = None if ack_id is None else (ack_id, now_s + self.timeout_s)
        if op.operation is Operation.DOWNLOAD:
            self._finish(op, MissionResult.from_mav(code), now_s, mav_result=code)
            return
        if op.operation is Operation.CLEAR:
            result = MissionResult.from_mav(code)
            if result is MissionResult.SUCCESS:
                self.known_count = 0
            self._finish(op, result, now_s, mav_result=code)
            return
        # upload
        if accepted:
            self._measured(op, now_s)
            self.known_count = len(op.items)
            self._emit(TransferProgress(op.token, op.operation, len(op.items), len(op.items)))
            self._finish(op, MissionResult.SUCCESS, now_s, mav_result=code)
        else:
            self._finish(op, MissionResult.from_mav(code), now_s, mav_result=code)

    def handle_mission_count(self, msg: MAVLinkMessage, now_s: float) -> None:
        if not self._from_target(msg):
            return
        op = self._active
        if op is None or op.operation is not Operation.DOWNLOAD:
            return
        if _mission_type(msg) != op.mission_type:
            return
        count = int(msg.count)
        if op.step is _Step.REQUEST_ITEMS and count == op.expected:
            return  # a duplicate, or the answer to a re-sent list request
        # Otherwise the first count, or the vehicle's mission changed under us: start over.
        self._measured(op, now_s)
        if count == 0:
            self._send_ack(mavlink.MAV_MISSION_ACCEPTED, op.mission_type)
            self.known_count = 0
            self._finish(op, MissionResult.SUCCESS, now_s)
            return
        op.step = _Step.REQUEST_ITEMS
        op.expected = count
        op.received.clear()
        op.next_seq = 0
        op.attempts = 0
        self._send_request(op, now_s)

    def handle_mission_item_int(self, msg: MAVLinkMessage, now_s: float) -> None:
        if self._from_target(msg):
            self._on_item(msg, now_s)

    def handle_mission_item(self, msg: MAVLinkMessage, now_s: float) -> None:
        """Legacy float item (from an old vehicle): taken like MISSION_ITEM_INT."""
        if self._from_target(msg):
            self._on_item(msg, now_s)

    def _on_item(self, msg: MAVLinkMessage, now_s: float) -> None:
        op = self._active
        if op is None or op.operation is not Operation.DOWNLOAD:
            return
        if op.step is not _Step.REQUEST_ITEMS or _mission_type(msg) != op.mission_type:
            return
        if int(msg.seq) != op.next_seq:
            return  # a duplicate or an answer to an older request
        try:
            item = MissionItem.from_message(msg)
        except (TypeError, ValueError, OverflowError):
            return
        self._measured(op, now_s)
        op.received.append(item)
        op.next_seq += 1
        op.attempts = 0
        self._emit(TransferProgress(op.token, op.operation, op.next_seq, op.expected))
        if op.next_seq < op.expected:
            self._send_request(op, now_s)
            return
        self._send_ack(mavlink.MAV_MISSION_ACCEPTED, op.mission_type)
        self.known_count = op.expected
        self._finish(op, MissionResult.SUCCESS, now_s, items=tuple(op.received))

    def handle_mission_current(self, msg: MAVLinkMessage, now_s: float) -> None:
        if not self._from_target(msg):
            return
        seq = int(msg.seq)
        total = int(getattr(msg, "total", 0))
        self.current, self.total = seq, total
        self._emit(CurrentReported(seq, total, int(getattr(msg, "mission_state", 0))))
        op = self._active
        if op is not None and op.operation is Operation.SET_CURRENT and seq == op.seq:
            self._finish(op, MissionResult.SUCCESS, now_s)

    def handle_mission_item_reached(self, msg: MAVLinkMessage, now_s: float) -> None:
        if self._from_target(msg):
            self._emit(ItemReached(int(msg.seq)))

    # -- internals -----------------------------------------------------------------
    def _token(self) -> int:
        self._tokens += 1
        return self._tokens

    def _submit(self, op: _Op, now_s: float) -> int:
        self._queue.append(op)
        if self._active is None:
            self._start_next(now_s)
        return op.token

    def _start_next(self, now_s: float) -> None:
        while self._active is None and self._queue:
            op = self._queue.popleft()
            problem = self._check(op)
            if problem is not None:
                self._emit(TransferDone(op.token, op.operation, problem, op.items))
                continue
            self._active = op
            if op.operation is Operation.UPLOAD:
                self._send_count(op, now_s)
            elif op.operation is Operation.DOWNLOAD:
                self._send_request_list(op, now_s)
            elif op.operation is Operation.CLEAR:
                self._send_clear(op, now_s)
            else:
                self._send_set_current(op, now_s)

    def _check(self, op: _Op) -> MissionResult | None:
        if op.operation is Operation.SET_CURRENT:
            if op.seq < 0 or op.seq > 0xFFFF:
                return MissionResult.CURRENT_INVALID
            if self.known_count is not None and op.seq >= self.known_count:
                return MissionResult.CURRENT_INVALID
            return None
        if op.operation is not Operation.UPLOAD or not op.items:
            return None
        if len(op.items) > 0xFFFF:
            return MissionResult.NO_SPACE
        if any(item.seq != i for i, item in enumerate(op.items)):
            return MissionResult.INVALID_SEQUENCE
        if sum(1 for item in op.items if item.current) != 1:
            return MissionResult.CURRENT_INVALID
        if any(item.mission_type != op.mission_type for item in op.items):
            return MissionResult.MISSION_TYPE_NOT_CONSISTENT
        return None

    def _finish(
        self,
        op: _Op,
        result: MissionResult,
        now_s: float,
        *,
        items: tuple[MissionItem, ...] | None = None,
        mav_result: int | None = None,
    ) -> None:
        if self._active is op:
            self._active = None
        if items is None:
            items = op.items if op.operation is Operation.UPLOAD else tuple(op.received)
        self._emit(TransferDone(op.token, op.operation, result, items, mav_result, op.resends))
        self._start_next(now_s)

    def _from_target(self, msg: MAVLinkMessage) -> bool:
        if msg.get_srcSystem() != self.target_system:
            return False
        if self.target_component not in (0, msg.get_srcComponent()):
            return False
        if self.own_system_id is not None and getattr(msg, "target_system", 0) not in (
            0,
            self.own_system_id,
        ):
            return False
        return self.own_component_id is None or getattr(msg, "target_component", 0) in (
            0,
            self.own_component_id,
        )

    def _arm(self, op: _Op, now_s: float, timeout_s: float) -> None:
        op.attempts += 1
        op.sent_once_s = now_s if op.attempts == 1 else None
        if self.rtt.srtt_s is not None:
            timeout_s = min(timeout_s, self.rtt.timeout_s(op.attempts))
        op.deadline_s = now_s + timeout_s

    def _measured(self, op: _Op, now_s: float) -> None:
        """An answer to the message awaiting one came: a round trip, if it was sent once."""
        if op.sent_once_s is not None:
            self.rtt.sample(now_s - op.sent_once_s)
            op.sent_once_s = None

    def _send_count(self, op: _Op, now_s: float) -> None:
        self._send(
            mavlink.MAVLink_mission_count_message(
                self.target_system, self.target_component, len(op.items), op.mission_type
            )
        )
        self._arm(op, now_s, self.timeout_s)

    def _send_item(self, op: _Op, seq: int, now_s: float) -> None:
        self._send(op.items[seq].to_message(self.target_system, self.target_component))
        # A re-request of an older item (perhaps a late duplicate) is served
        # without moving back: the vehicle may already be further on.
        op.next_seq = max(op.next_seq, seq + 1)
        self._arm(op, now_s, self.timeout_s)

    def _send_request_list(self, op: _Op, now_s: float) -> None:
        self._send(
            mavlink.MAVLink_mission_request_list_message(
                self.target_system, self.target_component, op.mission_type
            )
        )
        self._arm(op, now_s, self.timeout_s)

    def _send_request(self, op: _Op, now_s: float) -> None:
        self._send(
            mavlink.MAVLink_mission_request_int_message(
                self.target_system, self.target_component, op.next_seq, op.mission_type
            )
        )
        self._arm(op, now_s, self.item_timeout_s)

    def _send_clear(self, op: _Op, now_s: float) -> None:
        self._send(
            mavlink.MAVLink_mission_clear_all_message(
                self.target_system, self.target_component, op.mission_type
            )
        )
        self._arm(op, now_s, self.timeout_s)

    def _send_set_current(self, op: _Op, now_s: float) -> None:
        self._send(
            mavlink.MAVLink_mission_set_current_message(
                self.target_system, self.target_component, op.seq
            )
        )
        self._arm(op, now_s, self.timeout_s)

    def _send_ack(self, result: int, mission_type: int) -> None:
        self._send(
            mavlink.MAVLink_mission_ack_message(
                self.target_system, self.target_component, result, mission_type
            )
        )


def _mission_type(msg: MAVLinkMessage) -> int:
    return int(getattr(msg, "mission_type", MISSION))
