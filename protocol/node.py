"""One MAVLink system endpoint: decoding, target filtering, routing, service dispatch.

A ``Node`` is sans-I/O, like aioquic's connection: an adapter (the asyncio UDP
endpoint, the in-memory lockstep network) feeds it datagrams and the current
time, wakes it at ``get_timer()``, and sends what ``datagrams_to_send()``
returns. The node owns a ``Codec`` and a list of ``Microservice`` objects.

Receiving (``receive_datagram``): every frame of the datagram is decoded on
its own; the source address is recorded as a peer, and the frame's
``srcSystem`` as reachable at that address. A message whose
``target_system`` is nonzero and not ours is dropped (``dropped_by_target``),
as is one whose ``target_component`` is neither 0 (broadcast), nor our
component, nor (for the autopilot, component 1) 1. Everything else goes to
every service, in the order they were added. ``accept_any_target=True``
switches the filter off (a sniffer, a bridge).

Sending (``datagrams_to_send``): each message a service queued is encoded as
one frame per datagram with the node's own system/component ids. A message
with a nonzero ``target_system`` whose system was last heard from a known,
recent address goes there only (unicast); anything else is returned with the
address ``None``, which means "every recently heard peer and every
configured output" (``broadcast_addresses``).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from protocol.codec import Codec
from protocol.service import Microservice

Address = tuple[str, int]
"""Where a datagram comes from or goes to: (host, port)."""

DEFAULT_PEER_TIMEOUT_S = 10.0
MAV_COMP_ID_AUTOPILOT1 = 1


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
    datagrams_received: int = 0
    datagrams_sent: int = 0


@dataclass
class Peer:
    """An address we heard from, when, and which systems spoke from there."""

    address: Address
    last_heard_s: float
    system_ids: set[int] = field(default_factory=set)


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
    ) -> None:
        self.codec = Codec(system_id, component_id)
        self.system_id = system_id
        self.component_id = component_id
        self.services: list[Microservice] = list(services)
        self.peer_timeout_s = peer_timeout_s
        self.accept_any_target = accept_any_target
        self.counters = NodeCounters()
        self.peers: dict[Address, Peer] = {}
        self._route: dict[int, Address] = {}
        self._components = (
            frozenset({0, component_id, MAV_COMP_ID_AUTOPILOT1})
            if component_id == MAV_COMP_ID_AUTOPILOT1
            else frozenset({0, component_id})
        )
        self.now_s: float | None = None

    # -- configuration -------------------------------------------------------
    def add_service(self, service: Microservice) -> None:
        self.services.append(service)

    # -- inputs ----------------------------------------------------------------
    def receive_datagram(self, data: bytes, addr: Address | None, now_s: float) -> None:
        """Decode one datagram received from ``addr`` at ``now_s`` and dispatch it."""
        self.now_s = now_s
        counters = self.counters
        counters.datagrams_received += 1
        codec = self.codec
        bad_before = codec.bad_count
        msgs = codec.decode_datagram(data)
        counters.bad += codec.bad_count - bad_before
        if not msgs:
            return
        peer: Peer | None = None
        if addr is not None:
            peer = self.peers.get(addr)
            if peer is None:
                peer = self.peers[addr] = Peer(addr, now_s)
            else:
                peer.last_heard_s = now_s
        my_sys = self.system_id
        comps = self._components
        services = self.services
        check = not self.accept_any_target
        for msg in msgs:
            src = msg._header.srcSystem
            if peer is not None:
                if src not in peer.system_ids:
                    peer.system_ids.add(src)
                self._route[src] = peer.address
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
            for service in services:
                service.handle_message(msg, now_s)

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
        route = self._route
        for service in services:
            queued = service._outbox
            if not queued:
                continue
            service._outbox = []
            for msg in queued:
                dest: Address | None = None
                if route and _target_fields(type(msg))[0]:
                    tsys = msg.target_system
                    if tsys:
                        dest = self._route_to(tsys)
                out.append((encode(msg), dest))
        n = len(out)
        if n:
            self.counters.sent += n
            self.counters.datagrams_sent += n
        return out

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

    def address_of(self, system_id: int) -> Address | None:
        """The address ``system_id`` was last heard from, if still recent."""
        return self._route_to(system_id)

    def _route_to(self, system_id: int) -> Address | None:
        addr = self._route.get(system_id)
        if addr is None:
            return None
        now = self.now_s
        if now is not None and self.peers[addr].last_heard_s < now - self.peer_timeout_s:
            return None
        return addr
