"""One MAVLink system endpoint: decoding, target filtering, routing, service dispatch.

A ``Node`` is sans-I/O, like aioquic's connection: an adapter (the asyncio UDP
endpoint, the in-memory lockstep network) feeds it datagrams and the current
time, wakes it at ``get_timer()``, and sends what ``datagrams_to_send()``
returns. The node owns a ``Codec`` and a list of ``Microservice`` objects.

Receiving (``receive_datagram``): every frame of the datagram is decoded on
its own; the source address is recorded as a peer, and the frame's
(``srcSystem``, ``srcComponent``) as heard at that address. A frame that
repeats the previous one from the same (system, component), from the same
address, with the same sequence number and CRC is a link duplicate and is
dropped (``duplicates``); two stations sharing ids on two ports are not
mistaken for one. A datagram that ends inside a frame (a serial-to-UDP
bridge cuts frames anywhere) leaves that tail aside, per address (at most
``MAX_TAILS`` addresses, each tail shorter than one frame), to be put
before the next datagram from there. The tables a flood of spoofed senders
could grow are capped, the one heard longest ago going first: ``MAX_PEERS``
addresses, ``MAX_SOURCES`` (system, component) pairs and, per pair,
``MAX_SOURCE_ADDRESSES`` addresses (so a message for one system is never
sent to thousands of ports claiming it). A message whose ``target_system`` is
nonzero and not ours is dropped (``dropped_by_target``), as is one whose
``target_component`` is neither 0 (broadcast), nor our component, nor (for
the autopilot, component 1) 1. Everything else goes to every service that
handles its type (a ``handle_<type>`` method, or its own ``handle_message``),
in the order they were added: the node keeps, per message type, the list of
those handlers, so a station with a mission client per vehicle of a big fleet
does not call 200 of them with every position report. ``accept_any_target=True``
switches the filter off (a sniffer, a bridge).

Sending (``datagrams_to_send``): each message a service queued is encoded on
its own as one frame per datagram with the node's own system/component ids;
one that cannot be encoded (a field out of its type's range) is dropped,
counted (``unencodable``) and logged once per message type, and the rest of
the flush goes out. Routing follows the MAVLink routing rules: a message
with a nonzero ``target_system`` and ``target_component`` goes to every
address the (system, component) was heard from within ``peer_timeout_s``;
with ``target_component`` 0, or when that component was not heard, to every
recent address the system was heard from (a companion computer (1, 191) on
another port than its autopilot (1, 1), two ground stations on system 255);
anything else is returned with the address ``None``, which means "every
recently heard peer and every configured output" (``broadcast_addresses``).

Signing (``signing=``, a ``protocol.signing.SigningSession``): a keyed node
signs every frame it sends, stamped from ``wall_clock()`` (Unix seconds; the
adapter passes ``time.time``), and obeys only frames whose signature is right
and new on their stream. An unsigned MAVLink 2 HEARTBEAT or RADIO_STATUS
still makes its sender a peer (it is sent telemetry, as ArduPilot keeps
telemetry flowing to an unsigned GCS) but reaches no service; every other
unsigned, badly signed, replayed or MAVLink 1 frame is dropped. Both are
counted (``signed``, ``unsigned_heard``, ``unsigned_refused``,
``bad_signature``, ``replayed``), and ``refused_systems`` holds, per system
id, what first made the node refuse it (for a one-time message). A node
without a key does none of this: its per-frame cost is one test.
"""

from __future__ import annotations

import logging
import struct
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.service import Handler, Microservice
from protocol.signing import SigningSession, Verdict

Address = tuple[str, int]
"""Where a datagram comes from or goes to: (host, port)."""

log = logging.getLogger(__name__)

DEFAULT_PEER_TIMEOUT_S = 10.0
MAV_COMP_ID_AUTOPILOT1 = 1
#: Addresses whose datagram ended inside a frame, kept at once (the oldest go first).
MAX_TAILS = 64
#: Addresses kept as peers at once (the one heard longest ago goes first).
MAX_PEERS = 1024
#: (system, component) pairs kept at once for routing and duplicate detection.
MAX_SOURCES = 1024
#: Addresses kept per (system, component) for routing (a few: its radio, a relay).
MAX_SOURCE_ADDRESSES = 8
_NEVER = float("-inf")
#: What encoding a message with a field its type cannot hold raises.
_ENCODE_ERRORS = (struct.error, OverflowError, TypeError, ValueError)
#: Unsigned messages a keyed node takes as "a peer is there" (and nothing more).
_HEARD_UNSIGNED = (mavlink.MAVLink_heartbeat_message, mavlink.MAVLink_radio_status_message)
_STX_V2 = mavlink.PROTOCOL_MARKER_V2


@dataclass
class NodeCounters:
    """Frame counters of one node (readable at any time)."""

    received: int = 0
    """Frames decoded and accepted (dispatched to the services)."""
    sent: int = 0
    """Frames encoded for sending."""
    bad: int = 0
    """Unusable frames or garbage runs in received datagrams."""
    dropped_by_target: int = 0
    """Frames decoded but addressed to another system or component."""
    duplicates: int = 0
    """Frames dropped as a repeat of the previous frame from the same sender."""
    ignored: int = 0
    """Whole frames of a type no service handles: checked and counted, never decoded."""
    unencodable: int = 0
    """Messages a service queued that could not be encoded (dropped)."""
    datagrams_received: int = 0
    datagrams_sent: int = 0
    signed: int = 0
    """Keyed node: frames correctly signed and new on their stream (obeyed)."""
    unsigned_heard: int = 0
    """Keyed node: unsigned HEARTBEAT / RADIO_STATUS taken only as a sign of a peer."""
    unsigned_refused: int = 0
    """Keyed node: other unsigned frames, MAVLink 1 frames included (dropped)."""
    bad_signature: int = 0
    """Keyed node: frames whose signature is not the key's (dropped)."""
    replayed: int = 0
    """Keyed node: signed frames not new on their stream (dropped)."""


@dataclass
class Peer:
    """An address we heard from, and when."""

    address: Address
    last_heard_s: float


@dataclass
class _Source:
    """One (system, component) heard: from where and when, and its last frame."""

    addresses: dict[Address, float] = field(default_factory=dict)
    seq: int = -1
    crc: int | None = None
    last_from: Address | None = None
    system_id: int = 0
    last_s: float = _NEVER
    """When its last frame came (node clock, seconds): what eviction orders by."""

    def heard_at(self, addr: Address, now_s: float) -> None:
        """Note a frame from ``addr`` at ``now_s``; forget the stalest address past the cap."""
        addresses = self.addresses
        addresses[addr] = now_s
        if len(addresses) > MAX_SOURCE_ADDRESSES:
            del addresses[min(addresses, key=addresses.__getitem__)]


def _heard_at(peer: Peer) -> float:
    return peer.last_heard_s


# Per message class: (has target_system, has target_component). Filled lazily.
_TARGET_FIELDS: dict[type, tuple[bool, bool]] = {}


def _target_fields(cls: type) -> tuple[bool, bool]:
    try:
        return _TARGET_FIELDS[cls]
    except KeyError:
        names = getattr(cls, "fieldnames", ())
        flags = ("target_system" in names, "target_component" in names)
        _TARGET_FIELDS[cls] = flags
        return flags


class Node:
    """A MAVLink system (``system_id``/``component_id``) hosting microservices."""

    def __init__(
        self,
        system_id: int,
        component_id: int,
        services: Iterable[Microservice] = (),
        *,
        peer_timeout_s: float = DEFAULT_PEER_TIMEOUT_S,
        accept_any_target: bool = False,
        signing: SigningSession | None = None,
        wall_clock: Callable[[], float] | None = None,
    ) -> None:
        self.codec = Codec(system_id, component_id)
        self.signing: SigningSession | None = None
        self._wall_clock: Callable[[], float] | None = None
        self.use_signing(signing, wall_clock)
        self.refused_systems: dict[int, Verdict] = {}
        """Keyed node: per system id (so at most 256), the verdict that first refused it."""
        self.system_id = system_id
        self.component_id = component_id
        self.services: list[Microservice] = list(services)
        #: Per message class, the handlers of the services that take it, in service order;
        #: built for ``_dispatch_services`` services (rebuilt when a service is added, as
        #: are the codec's ``ignored_ids``; -1: not built yet).
        self._dispatch: dict[type, tuple[Handler, ...]] = {}
        self._dispatch_services = -1
        self.peer_timeout_s = peer_timeout_s
        self.accept_any_target = accept_any_target
        self.counters = NodeCounters()
        self.peers: dict[Address, Peer] = {}
        # Keyed by system * 256 + component (cheaper to build per frame than a tuple).
        self._sources: dict[int, _Source] = {}
        self._sources_of_system: dict[int, list[_Source]] = {}
        self._tails: dict[Address, bytes] = {}
        self._unencodable_logged: set[str] = set()
        self._components = (
            frozenset({0, component_id, MAV_COMP_ID_AUTOPILOT1})
            if component_id == MAV_COMP_ID_AUTOPILOT1
            else frozenset({0, component_id})
        )
        self.now_s: float | None = None

    # -- configuration -------------------------------------------------------
    def add_service(self, service: Microservice) -> None:
        self.services.append(service)

    def use_signing(
        self, signing: SigningSession | None, wall_clock: Callable[[], float] | None = None
    ) -> None:
        """Sign and verify with ``signing`` from now on (None: neither).

        ``wall_clock()`` gives the Unix time the stamps follow; without it a
        keyed node's stamps only count up from the session's last.
        """
        self.signing = signing
        self._wall_clock = wall_clock
        self.codec.use_signing(signing)
        self._dispatch_services = -1  # a keyed node ignores nothing (see _unhandled_ids)

    # -- inputs ----------------------------------------------------------------
    def receive_datagram(self, data: bytes, addr: Address | None, now_s: float) -> None:
        """Decode one datagram received from ``addr`` at ``now_s`` and dispatch it."""
        self.now_s = now_s
        counters = self.counters
        counters.datagrams_received += 1
        codec = self.codec
        if len(self.services) != self._dispatch_services:
            self._dispatch = {}
            self._dispatch_services = len(self.services)
            codec.ignored_ids = self._unhandled_ids()
        bad_before = codec.bad_count
        ignored_before = codec.ignored_count
        if addr is None:
            msgs = codec.decode_datagram(data)
        else:
            tails = self._tails
            if tails:
                tail = tails.pop(addr, None)
                if tail is not None:
                    data = tail + data
            msgs, end = codec.decode_frames(data)
            if end < len(data):
                if len(tails) >= MAX_TAILS:
                    del tails[next(iter(tails))]
                tails[addr] = bytes(data[end:])
        counters.bad += codec.bad_count - bad_before
        # (Ignored frames are an unkeyed node's: each makes its sender a peer, as any frame.)
        ignored = codec.ignored_count - ignored_before
        counters.ignored += ignored
        if self.signing is not None and msgs:
            msgs = self._obeyed(msgs, addr, now_s)
        if addr is not None and (msgs or ignored):
            self._hear(addr, now_s)
        if not msgs:
            return
        my_sys = self.system_id
        comps = self._components
        dispatch = self._dispatch
        sources = self._sources
        check = not self.accept_any_target
        for msg in msgs:
            header = msg._header
            key = header.srcSystem << 8 | header.srcComponent
            source = sources.get(key)
            if source is None:
                source = self._add_source(key, header.srcSystem)
            elif header.seq == source.seq and msg._crc == source.crc and addr == source.last_from:
                counters.duplicates += 1
                continue
            source.seq = header.seq
            source.crc = msg._crc
            source.last_from = addr
            source.last_s = now_s
            if addr is not None:
                source.heard_at(addr, now_s)
            if check:
                has_sys, has_comp = _target_fields(type(msg))
                if has_sys:
                    tsys = msg.target_system
                    if tsys != 0 and tsys != my_sys:
                        counters.dropped_by_target += 1
                        continue
                    if has_comp and msg.target_component not in comps:
                        counters.dropped_by_target += 1
                        continue
            counters.received += 1
            handlers = dispatch.get(type(msg))
            if handlers is None:
                handlers = dispatch[type(msg)] = self._handlers_of(msg.get_type())
            for handler in handlers:
                handler(msg, now_s)

    def _unhandled_ids(self) -> frozenset[int]:
        """The message ids no service handles (none if one takes every message).

        A keyed node decodes every frame: each signed one moves its stream's timestamp
        on (replay protection) and makes its sender a peer, whatever its type.
        """
        if self.signing is not None:
            return frozenset()
        return frozenset(
            msg_id
            for msg_id, msgtype in mavlink.mavlink_map.items()
            if not self._handlers_of(msgtype.msgname)
        )

    def _handlers_of(self, msg_type: str) -> tuple[Handler, ...]:
        """The handlers the services have for messages of type ``msg_type``, in service order."""
        name = "handle_" + msg_type.lower()
        handlers: list[Handler] = []
        for service in self.services:
            if type(service).handle_message is not Microservice.handle_message:
                handlers.append(service.handle_message)  # it dispatches for itself
            else:
                handler = getattr(service, name, None)
                if handler is not None:
                    handlers.append(handler)
        return tuple(handlers)

    def _obeyed(
        self, msgs: list[MAVLinkMessage], addr: Address | None, now_s: float
    ) -> list[MAVLinkMessage]:
        """The frames a keyed node obeys; hears the unsigned HEARTBEAT / RADIO_STATUS."""
        signing = self.signing
        assert signing is not None
        counters = self.counters
        obeyed: list[MAVLinkMessage] = []
        for msg in msgs:
            frame = msg._msgbuf
            verdict = signing.verify(frame)
            if verdict is Verdict.SIGNED:
                counters.signed += 1
                obeyed.append(msg)
                continue
            header = msg._header
            if verdict is Verdict.UNSIGNED:
                if type(msg) in _HEARD_UNSIGNED and frame[0] == _STX_V2:
                    counters.unsigned_heard += 1
                    if addr is not None:
                        self._hear(addr, now_s)
                        key = header.srcSystem << 8 | header.srcComponent
                        source = self._sources.get(key) or self._add_source(key, header.srcSystem)
                        source.last_s = now_s
                        source.heard_at(addr, now_s)
                else:
                    counters.unsigned_refused += 1
            elif verdict is Verdict.BAD_SIGNATURE:
                counters.bad_signature += 1
            else:
                counters.replayed += 1
            self.refused_systems.setdefault(header.srcSystem, verdict)
        return obeyed

    def _hear(self, addr: Address, now_s: float) -> None:
        peers = self.peers
        peer = peers.get(addr)
        if peer is None:
            if len(peers) >= MAX_PEERS:
                # Only a new address pays for the search, and only when the table is full.
                del peers[min(peers.values(), key=_heard_at).address]
            peers[addr] = Peer(addr, now_s)
        else:
            peer.last_heard_s = now_s

    def _add_source(self, key: int, system_id: int) -> _Source:
        sources = self._sources
        if len(sources) >= MAX_SOURCES:
            oldest_key = min(sources, key=lambda k: sources[k].last_s)
            oldest = sources.pop(oldest_key)
            of_system = self._sources_of_system[oldest.system_id]
            of_system.remove(oldest)
            if not of_system:
                del self._sources_of_system[oldest.system_id]
        source = sources[key] = _Source(system_id=system_id)
        self._sources_of_system.setdefault(system_id, []).append(source)
        return source

    def handle_timer(self, now_s: float) -> None:
        """Wake every service whose deadline has come."""
        self.now_s = now_s
        for service in self.services:
            deadline = service.get_timer()
            if deadline is not None and deadline <= now_s:
                service.handle_timer(now_s)

    def get_timer(self) -> float | None:
        """Earliest deadline over the services (seconds), or None."""
        best: float | None = None
        for service in self.services:
            deadline = service.get_timer()
            if deadline is not None and (best is None or deadline < best):
                best = deadline
        return best

    # -- outputs ---------------------------------------------------------------
    def datagrams_to_send(self, now_s: float | None = None) -> list[tuple[bytes, Address | None]]:
        """Encode what the services queued: (frame, unicast address or None for all)."""
        if now_s is not None:
            self.now_s = now_s
        out: list[tuple[bytes, Address | None]] = []
        services = self.services
        for service in services:
            if service._outbox:
                break
        else:
            return out  # nothing queued: the common case after a delivery
        encode = self.codec.encode
        clock = self._wall_clock
        unix_time_s = None if clock is None or self.signing is None else clock()
        routed = bool(self._sources)
        frames = 0
        for service in services:
            queued = service._outbox
            if not queued:
                continue
            service._outbox = []
            for msg in queued:
                try:
                    frame = encode(msg, unix_time_s)
                except _ENCODE_ERRORS as exc:
                    self._drop_unencodable(msg, exc)
                    continue
                frames += 1
                if routed:
                    has_sys, has_comp = _target_fields(type(msg))
                    if has_sys and msg.target_system:
                        dests = self.addresses_of(
                            msg.target_system, msg.target_component if has_comp else 0
                        )
                        if dests:
                            for dest in dests:
                                out.append((frame, dest))
                            continue
                out.append((frame, None))
        self.counters.sent += frames
        self.counters.datagrams_sent += len(out)
        return out

    def _drop_unencodable(self, msg: Any, exc: Exception) -> None:
        self.counters.unencodable += 1
        kind = msg.get_type()
        if kind not in self._unencodable_logged:
            self._unencodable_logged.add(kind)
            log.warning(
                "system %d: %s cannot be encoded (%s); dropped, and so is every later "
                "one that cannot (counters.unencodable), the rest is sent",
                self.system_id, kind, exc,
            )  # fmt: skip

    def take_events(self) -> list[Any]:
        """Drain the events of every service, service by service."""
        events: list[Any] = []
        for service in self.services:
            if service._events:
                events.extend(service.take_events())
        return events

    # -- peers -----------------------------------------------------------------
    def recent_peers(self, now_s: float | None = None) -> list[Address]:
        """Addresses heard from within ``peer_timeout_s`` (all known if no time yet)."""
        now = self.now_s if now_s is None else now_s
        if now is None:
            return list(self.peers)
        horizon = now - self.peer_timeout_s
        return [a for a, p in self.peers.items() if p.last_heard_s >= horizon]

    def broadcast_addresses(
        self, outputs: Iterable[Address] = (), now_s: float | None = None
    ) -> list[Address]:
        """Where an unaddressed datagram goes: recent peers, then outputs, no repeats."""
        dests = self.recent_peers(now_s)
        seen = set(dests)
        for out in outputs:
            if out not in seen:
                seen.add(out)
                dests.append(out)
        return dests

    def addresses_of(self, system_id: int, component_id: int = 0) -> list[Address]:
        """Where a message for (``system_id``, ``component_id``) goes; [] if not heard.

        Every address the (system, component) was heard from within
        ``peer_timeout_s``; for component 0, or one not heard, every such
        address of any component of the system.
        """
        now = self.now_s
        horizon = _NEVER if now is None else now - self.peer_timeout_s
        found: list[Address] = []
        if component_id:
            source = self._sources.get(system_id << 8 | component_id)
            if source is not None:
                for a, t in source.addresses.items():
                    if t >= horizon:
                        found.append(a)
                if found:
                    return found
        for source in self._sources_of_system.get(system_id, ()):
            for a, t in source.addresses.items():
                if t >= horizon and a not in found:
                    found.append(a)
        return found


SIGNING_COUNTERS = ("signed", "unsigned_heard", "unsigned_refused", "bad_signature", "replayed")
"""The ``NodeCounters`` fields about signing, in the order reports list them."""


def signing_counts(nodes: Iterable[Node]) -> dict[str, int] | None:
    """The signing counters summed over the keyed ``nodes`` (None if none is keyed)."""
    keyed = [node.counters for node in nodes if node.signing is not None]
    if not keyed:
        return None
    return {name: sum(getattr(c, name) for c in keyed) for name in SIGNING_COUNTERS}


def signing_text(nodes: Iterable[Node]) -> str:
    """`` signed=N unsigned-heard=H refused: unsigned=U bad-signature=B replayed=R``, or ""."""
    counts = signing_counts(nodes)
    if counts is None:
        return ""
    return (
        f" signed={counts['signed']} unsigned-heard={counts['unsigned_heard']} refused: "
        f"unsigned={counts['unsigned_refused']} bad-signature={counts['bad_signature']} "
        f"replayed={counts['replayed']}"
    )
