"""Mission transfer, vehicle side: the server of https://mavlink.io/en/services/mission.html.

A pure state machine (see :mod:`protocol.service`): decoded messages and the
current time in; messages, a timer deadline and typed events out.

Upload (GCS to vehicle) is atomic. Items are collected aside and handed to
the :class:`MissionStore` only when the last one has arrived and every one
passed :class:`~protocol.mission_items.ItemRules`; a rejected item, a
cancellation, a timeout or a restart leaves the stored mission as it was.
Items come in order: a duplicate (seq already received) is dropped, an item
ahead of the expected one is dropped and the expected one requested again.
The server re-sends its ``MISSION_REQUEST_INT`` every ``item_timeout_s`` and
gives up with ``MISSION_ACK`` OPERATION_CANCELLED once nothing of the upload
(an item, any item, or its ``MISSION_COUNT``) has come from the GCS for
``upload_timeout_s``, 5 s as PX4's mission manager (ArduPilot waits 8 s). A
count of re-sends would be a budget of 1.25 s: a station on a busy machine
that answered each request 1 s late had every upload cancelled, though every
item came. Once it has measured round trips to the GCS (a request sent once, its item
back), it waits the retransmission timeout of :mod:`protocol.rtt` instead, at
least ``item_timeout_s`` and at most six times it (the protocol's 1.5 s at
the default): over a link slower than 250 ms each request was re-sent before
its item could come, each re-send drew the item again, and both ends spent
their retries on copies.
Every upload refused (NO_SPACE, DENIED to a second GCS's ``MISSION_COUNT``, an item
rejected, the re-sends given up) also says so in a STATUSTEXT (WARNING) naming the
result, for the operator.
While one GCS (system id, component id) uploads, every other one gets DENIED
for uploads, downloads and clears, except that an upload no item of which has
come yet gives way to another GCS's ``MISSION_COUNT`` (the server holds one
transfer: a flood of openings from spoofed senders that never send an item
cannot keep the real station out); the uploading GCS itself may restart with
a new ``MISSION_COUNT`` (any count, the same too: the upload starts again at
item 0, so two plans are never mixed), and a download or clear it starts
ends its upload.
If the last ``MISSION_ITEM_INT`` of a finished upload arrives again (the
ACK was lost and the GCS re-sent its item), the ACK is sent again.

Download is stateless: ``MISSION_REQUEST_LIST`` is answered with
``MISSION_COUNT``, each ``MISSION_REQUEST_INT`` or legacy ``MISSION_REQUEST``
with ``MISSION_ITEM_INT`` (``current`` set on the vehicle's current item),
an out-of-range seq with ``MISSION_ACK`` INVALID_SEQUENCE.

Only ``MAV_MISSION_TYPE_MISSION`` is kept: fence and rally get UNSUPPORTED
(``MISSION_CLEAR_ALL`` with ``MAV_MISSION_TYPE_ALL`` clears the mission).

The vehicle sequences the mission; the server only stores and reports. The
vehicle calls :meth:`MissionServer.set_current` and
:meth:`MissionServer.item_reached` as it flies (broadcasting
``MISSION_CURRENT`` and ``MISSION_ITEM_REACHED``), its command server calls
:meth:`MissionServer.do_set_mission_current` for
``MAV_CMD_DO_SET_MISSION_CURRENT``, and it drains the events
:class:`MissionReplaced`, :class:`MissionCleared`, :class:`CurrentChanged`
(and, for its log, :class:`UploadFailed`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.mission_items import ItemRules, MissionItem
from protocol.rtt import RetransmitTimeout
from protocol.service import Microservice

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
Peer = tuple[int, int]
"""A GCS as (system id, component id)."""


# -- events for the vehicle ---------------------------------------------------------
@dataclass(frozen=True)
class MissionReplaced:
    """A new mission was uploaded and stored; fly ``items`` from item ``current``."""

    items: tuple[MissionItem, ...]
    current: int


@dataclass(frozen=True)
class MissionCleared:
    """The mission was cleared (``MISSION_CLEAR_ALL`` or an upload of 0 items)."""


@dataclass(frozen=True)
class CurrentChanged:
    """A GCS set the current item to ``seq`` (``MISSION_SET_CURRENT`` or the command)."""

    seq: int


@dataclass(frozen=True)
class UploadFailed:
    """An upload from ``peer`` ended without a new mission; ``result`` is a MAV_MISSION_RESULT."""

    peer: Peer
    result: int
    received: int
    count: int


# -- storage, apart from the transfer ---------------------------------------------
class MissionStore(Protocol):
    """Where the accepted mission lives; the transfer only ever replaces it whole."""

    def load(self) -> tuple[MissionItem, ...]:
        """The stored mission."""
        ...

    def replace(self, items: tuple[MissionItem, ...]) -> None:
        """Store ``items`` in place of the mission (an empty tuple clears it)."""
        ...


@dataclass
class MemoryMissionStore:
    """A :class:`MissionStore` in memory."""

    items: tuple[MissionItem, ...] = ()

    def load(self) -> tuple[MissionItem, ...]:
        return self.items

    def replace(self, items: tuple[MissionItem, ...]) -> None:
        self.items = items


@dataclass
class _Upload:
    peer: Peer
    count: int
    items: list[MissionItem] = field(default_factory=list)
    deadline_s: float = 0.0
    resends: int = 0
    #: When the GCS last sent anything of this upload (its count, an item).
    heard_s: float = 0.0
    #: When the request awaiting its item was sent, if sent once (Karn: else None).
    sent_once_s: float | None = None


@dataclass(frozen=True)
class _Finished:
    peer: Peer
    last_item: MissionItem


class MissionServer(Microservice):
    """The vehicle's mission server.

    ``system_id``/``component_id`` are the vehicle's own: messages addressed
    to another system or component are ignored (target 0 is everyone,
    component 1 the autopilot). ``capacity`` is the most items a mission may
    hold (more gets NO_SPACE). ``item_timeout_s`` is the wait before a
    ``MISSION_REQUEST_INT`` is sent again during an upload (the protocol's 250 ms),
    ``upload_timeout_s`` the silence of the GCS after which the upload is given up
    (5 s), both in the server's clock. ``current_interval_s`` is the period of the
    ``MISSION_CURRENT`` broadcast (None: only on change, leaving the stream to a
    scheduler that calls :meth:`mission_current_message`).
    """

    def __init__(
        self,
        system_id: int = 1,
        component_id: int = 1,
        *,
        capacity: int = 1000,
        rules: ItemRules | None = None,
        store: MissionStore | None = None,
        item_timeout_s: float = 0.25,
        upload_timeout_s: float = 5.0,
        current_interval_s: float | None = 1.0,
    ) -> None:
        super().__init__()
        self.system_id = system_id
        self.component_id = component_id
        self.capacity = capacity
        self.rules = rules if rules is not None else ItemRules()
        self.store: MissionStore = store if store is not None else MemoryMissionStore()
        self.item_timeout_s = item_timeout_s  # (also makes self.rtt)
        self.upload_timeout_s = upload_timeout_s
        self.current_interval_s = current_interval_s
        self.mission_state = mavlink.MISSION_STATE_UNKNOWN
        self._items: tuple[MissionItem, ...] = tuple(self.store.load())
        self._current = _initial_current(self._items)
        self._upload: _Upload | None = None
        self._finished: _Finished | None = None
        self._next_current_s: float | None = 0.0 if current_interval_s else None
        #: Counters for tests and logs.
        #: ``items_rejected``: items the rules refused (a NaN or infinite position among
        #: them), each failing its upload, so none reaches the vehicle's controller.
        self.stats = {"requests_resent": 0, "commits": 0, "uploads_failed": 0, "items_rejected": 0}

    @property
    def item_timeout_s(self) -> float:
        """The protocol's wait for a requested item, and the shortest wait, seconds."""
        return self._item_timeout_s

    @item_timeout_s.setter
    def item_timeout_s(self, value: float) -> None:
        self._item_timeout_s = value
        #: Round trips to the GCS, and the wait for an item they give.
        self.rtt = RetransmitTimeout(max_s=_MAX_ITEM_TIMEOUTS * value, min_s=value, initial_s=value)

    # -- what the vehicle reads -------------------------------------------------------
    @property
    def items(self) -> tuple[MissionItem, ...]:
        """The stored mission (never a partial upload)."""
        return self._items

    @property
    def current(self) -> int:
        """Sequence number of the current item (0 for an empty mission)."""
        return self._current

    @property
    def uploading(self) -> bool:
        """True while an upload is in progress."""
        return self._upload is not None

    # -- what the vehicle calls ---------------------------------------------------------
    def load(self, items: Sequence[MissionItem], current: int = 0) -> int:
        """Store ``items`` without a transfer (e.g. scripted waypoints).

        Returns the MAV_MISSION_RESULT: the items must be numbered 0..n-1,
        fit ``capacity`` and pass the rules. Broadcasts MISSION_CURRENT.
        """
        new = tuple(items)
        if len(new) > self.capacity:
            return mavlink.MAV_MISSION_NO_SPACE
        for seq, item in enumerate(new):
            if item.seq != seq:
                return mavlink.MAV_MISSION_INVALID_SEQUENCE
            result = self.rules.check(item)
            if result != mavlink.MAV_MISSION_ACCEPTED:
                return result
        if new and not 0 <= current < len(new):
            return mavlink.MAV_MISSION_INVALID_SEQUENCE
        self._commit(new, current if new else 0, emit=False)
        return mavlink.MAV_MISSION_ACCEPTED

    def set_current(self, seq: int) -> bool:
        """The vehicle now flies toward item ``seq``: broadcast MISSION_CURRENT.

        Returns False (and changes nothing) if ``seq`` is not an item.
        """
        if not 0 <= seq < len(self._items):
            return False
        self._current = seq
        self._send(self.mission_current_message())
        return True

    def item_reached(self, seq: int) -> None:
        """The vehicle reached item ``seq``: broadcast MISSION_ITEM_REACHED."""
        if 0 <= seq < len(self._items):
            self._send(mavlink.MAVLink_mission_item_reached_message(seq))

    def set_mission_state(self, state: int) -> None:
        """The MISSION_STATE the vehicle reports in MISSION_CURRENT (e.g. ACTIVE)."""
        if state != self.mission_state:
            self.mission_state = state
            self._send(self.mission_current_message())

    def do_set_mission_current(self, seq: int, now_s: float = 0.0) -> bool:
        """``MAV_CMD_DO_SET_MISSION_CURRENT`` (param1 = seq), as the command server's hook.

        Matches ``protocol.commands.SetMissionCurrentHook``: True when ``seq``
        is an item (MISSION_CURRENT broadcast, :class:`CurrentChanged`
        emitted), False otherwise (the command server then ACKs DENIED).
        """
        return self._change_current(seq)

    def mission_current_message(self) -> mavlink.MAVLink_mission_current_message:
        """MISSION_CURRENT as it stands (for a stream scheduler, or on change)."""
        total = len(self._items) if self._items else 0xFFFF
        state = self.mission_state
        if state == mavlink.MISSION_STATE_UNKNOWN:
            state = (
                mavlink.MISSION_STATE_NOT_STARTED
                if self._items
                else mavlink.MISSION_STATE_NO_MISSION
            )
        return mavlink.MAVLink_mission_current_message(self._current, total, state, 0)

    # -- timer ----------------------------------------------------------------------
    def get_timer(self) -> float | None:
        current_s = self._next_current_s
        if self._upload is None:
            return current_s
        upload_s = self._upload.deadline_s
        return upload_s if current_s is None else min(upload_s, current_s)

    def handle_timer(self, now_s: float) -> None:
        if self._next_current_s is not None and now_s >= self._next_current_s:
            self._send(self.mission_current_message())
            self._next_current_s = now_s + (self.current_interval_s or 1.0)
        up = self._upload
        if up is None or now_s < up.deadline_s:
            return
        if now_s - up.heard_s >= self.upload_timeout_s:
            self._fail_upload(mavlink.MAV_MISSION_OPERATION_CANCELLED, tell_peer=True)
            return
        up.resends += 1
        self.stats["requests_resent"] += 1
        self._request(up, now_s)

    # -- upload ---------------------------------------------------------------------
    def handle_mission_count(self, msg: MAVLinkMessage, now_s: float) -> None:
        if not self._for_me(msg):
            return
        peer = _peer(msg)
        if self._refused_type(msg, peer, (MISSION,)):
            return
        count = int(msg.count)
        up = self._upload
        if up is not None:
            if peer != up.peer and up.items:
                self._refuse(peer, mavlink.MAV_MISSION_DENIED)
                return
            # The same GCS sent MISSION_COUNT again: it restarts, perhaps with another
            # plan of the same length, so start again at item 0 (ArduPilot does) rather
            # than keep items of a plan it may no longer serve. A repeat because our
            # request was lost costs nothing; link duplicates never get here (Node).
            self._upload = None
        if count > self.capacity:
            self._refuse(peer, mavlink.MAV_MISSION_NO_SPACE)
            return
        self._finished = None
        if count == 0:
            self._commit((), 0)
            self._ack(peer, mavlink.MAV_MISSION_ACCEPTED)
            return
        self._upload = _Upload(peer=peer, count=count, heard_s=now_s)
        self._request(self._upload, now_s)

    def handle_mission_item_int(self, msg: MAVLinkMessage, now_s: float) -> None:
        if not self._for_me(msg):
            return
        self._receive_item(msg, now_s)

    def handle_mission_item(self, msg: MAVLinkMessage, now_s: float) -> None:
        """Legacy float item: accepted like MISSION_ITEM_INT (lat/lon converted to degE7)."""
        if not self._for_me(msg):
            return
        self._receive_item(msg, now_s)

    def _receive_item(self, msg: MAVLinkMessage, now_s: float) -> None:
        peer = _peer(msg)
        up = self._upload
        seq = int(msg.seq)
        if up is None:
            done = self._finished
            if done is not None and peer == done.peer and seq == done.last_item.seq:
                self._ack(peer, mavlink.MAV_MISSION_ACCEPTED)  # our ACK was lost
            return
        if peer != up.peer:
            self._ack(peer, mavlink.MAV_MISSION_DENIED)
            return
        if _mission_type(msg) != MISSION:
            return
        up.heard_s = now_s
        expected = len(up.items)
        if seq < expected:
            return  # duplicate of an item we hold
        if seq > expected:
            self._request(up, now_s)  # out of order: ask again for the one we need
            up.sent_once_s = None  # (a second request for it: its answer times nothing)
            return
        if up.sent_once_s is not None:
            self.rtt.sample(now_s - up.sent_once_s)
        try:
            item = MissionItem.from_message(msg)
        except (TypeError, ValueError, OverflowError):
            self._fail_upload(mavlink.MAV_MISSION_ERROR, tell_peer=True)
            return
        result = self.rules.check(item)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self.stats["items_rejected"] += 1
            self._fail_upload(result, tell_peer=True)
            return
        up.items.append(item)
        up.resends = 0
        if len(up.items) < up.count:
            self._request(up, now_s)
            return
        self._upload = None
        items = tuple(up.items)
        self._commit(items, _initial_current(items))
        self._finished = _Finished(peer=up.peer, last_item=items[-1])
        self._ack(up.peer, mavlink.MAV_MISSION_ACCEPTED)

    def handle_mission_ack(self, msg: MAVLinkMessage, now_s: float) -> None:
        if not self._for_me(msg):
            return
        up = self._upload
        if up is None or _peer(msg) != up.peer or _mission_type(msg) != MISSION:
            return  # e.g. the ACK that ends a download: nothing to do
        if int(msg.type) != mavlink.MAV_MISSION_ACCEPTED:
            # The GCS cancelled (or failed): keep the old mission.
            self._fail_upload(int(msg.type), tell_peer=False)

    # -- download ---------------------------------------------------------------------
    def handle_mission_request_list(self, msg: MAVLinkMessage, now_s: float) -> None:
        if not self._for_me(msg):
            return
        peer = _peer(msg)
        if self._refused_type(msg, peer, (MISSION,)):
            return
        if not self._idle_for(peer):
            self._ack(peer, mavlink.MAV_MISSION_DENIED)
            return
        self._send(
            mavlink.MAVLink_mission_count_message(peer[0], peer[1], len(self._items), MISSION)
        )

    def handle_mission_request_int(self, msg: MAVLinkMessage, now_s: float) -> None:
        if not self._for_me(msg):
            return
        self._send_item(msg)

    def handle_mission_request(self, msg: MAVLinkMessage, now_s: float) -> None:
        """Legacy request: answered with MISSION_ITEM_INT, as the protocol asks."""
        if not self._for_me(msg):
            return
        self._send_item(msg)

    def _send_item(self, msg: MAVLinkMessage) -> None:
        peer = _peer(msg)
        if self._refused_type(msg, peer, (MISSION,)):
            return
        if self._upload is not None:
            self._ack(peer, mavlink.MAV_MISSION_DENIED)
            return
        seq = int(msg.seq)
        if not 0 <= seq < len(self._items):
            self._ack(peer, mavlink.MAV_MISSION_INVALID_SEQUENCE)
            return
        item = self._items[seq]
        current = int(seq == self._current)
        if item.current != current:
            item = item.with_seq(seq, current=bool(current))
        self._send(item.to_message(peer[0], peer[1]))

    # -- clear and set current -----------------------------------------------------------
    def handle_mission_clear_all(self, msg: MAVLinkMessage, now_s: float) -> None:
        if not self._for_me(msg):
            return
        peer = _peer(msg)
        if self._refused_type(msg, peer, (MISSION, mavlink.MAV_MISSION_TYPE_ALL)):
            return
        mission_type = _mission_type(msg)
        if not self._idle_for(peer):
            self._ack(peer, mavlink.MAV_MISSION_DENIED, mission_type)
            return
        self._finished = None
        self._commit((), 0)
        self._ack(peer, mavlink.MAV_MISSION_ACCEPTED, mission_type)

    def handle_mission_set_current(self, msg: MAVLinkMessage, now_s: float) -> None:
        if not self._for_me(msg):
            return
        seq = int(msg.seq)
        if not self._change_current(seq):
            self._send_text(f"MISSION_SET_CURRENT: no item {seq} (mission has {len(self._items)})")

    # -- internals ---------------------------------------------------------------------
    def _for_me(self, msg: MAVLinkMessage) -> bool:
        """Addressed to this vehicle: target 0 means everyone."""
        return getattr(msg, "target_system", 0) in (0, self.system_id) and getattr(
            msg, "target_component", 0
        ) in (0, self.component_id)

    def _refused_type(self, msg: MAVLinkMessage, peer: Peer, stored: tuple[int, ...]) -> bool:
        """Answer UNSUPPORTED to a mission type not in ``stored``; True if it did."""
        mission_type = _mission_type(msg)
        if mission_type in stored:
            return False
        self._ack(peer, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
        return True

    def _idle_for(self, peer: Peer) -> bool:
        """True if ``peer`` may start a download or clear; ends its own upload if any."""
        up = self._upload
        if up is None:
            return True
        if up.peer != peer:
            return False
        self._fail_upload(mavlink.MAV_MISSION_OPERATION_CANCELLED, tell_peer=False)
        return True

    def _request(self, up: _Upload, now_s: float) -> None:
        self._send(
            mavlink.MAVLink_mission_request_int_message(
                up.peer[0], up.peer[1], len(up.items), MISSION
            )
        )
        up.sent_once_s = now_s if up.resends == 0 else None
        up.deadline_s = now_s + self.rtt.timeout_s()

    def _refuse(self, peer: Peer, result: int, *, at_item: int | None = None) -> None:
        """NACK an upload and tell the operator why (STATUSTEXT, WARNING)."""
        self._ack(peer, result)
        name = mavlink.enums["MAV_MISSION_RESULT"][result].name.removeprefix("MAV_MISSION_")
        where = "" if at_item is None else f" at item {at_item}"
        self._send_text(f"Mission refused: {name}{where}")

    def _ack(self, peer: Peer, result: int, mission_type: int = MISSION) -> None:
        self._send(mavlink.MAVLink_mission_ack_message(peer[0], peer[1], result, mission_type))

    def _fail_upload(self, result: int, *, tell_peer: bool) -> None:
        up = self._upload
        if up is None:
            return
        self._upload = None
        self.stats["uploads_failed"] += 1
        if tell_peer:
            self._refuse(up.peer, result, at_item=len(up.items))
        self._emit(
            UploadFailed(peer=up.peer, result=result, received=len(up.items), count=up.count)
        )

    def _commit(self, items: tuple[MissionItem, ...], current: int, *, emit: bool = True) -> None:
        self.store.replace(items)
        self._items = items
        self._current = current
        self.stats["commits"] += 1
        if emit:
            self._emit(MissionReplaced(items, current) if items else MissionCleared())
        self._send(self.mission_current_message())

    def _change_current(self, seq: int) -> bool:
        if not 0 <= seq < len(self._items):
            return False
        self._current = seq
        self._emit(CurrentChanged(seq))
        self._send(self.mission_current_message())
        return True


#: The longest wait for a requested item, in ``item_timeout_s``: 1.5 s at the default.
_MAX_ITEM_TIMEOUTS = 6.0


def _peer(msg: MAVLinkMessage) -> Peer:
    return (msg.get_srcSystem(), msg.get_srcComponent())


def _mission_type(msg: MAVLinkMessage) -> int:
    return int(getattr(msg, "mission_type", MISSION))


def _initial_current(items: Sequence[MissionItem]) -> int:
    for item in items:
        if item.current:
            return item.seq
    return 0
