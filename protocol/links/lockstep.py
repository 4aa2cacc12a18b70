"""An in-memory datagram network driven by an explicit clock, for tests and headless runs.

Nodes are attached at addresses; every datagram a node sends goes, as bytes,
through ``Node.receive_datagram`` of the node at the destination after the
link's latency, unless the link loses it. Unaddressed datagrams go to the
sender's recent peers and its configured ``outputs`` (as over UDP). Time only
moves when the caller says: ``advance_to(t)`` processes, in time order, every
delivery and every node timer up to ``t``; ``run_until(pred, deadline_s)``
advances in steps until ``pred()`` holds.

Each directed link (src -> dst) has a ``LinkProfile``
(:mod:`protocol.links.impairment`: loss and duplication probabilities, base
latency plus uniform jitter, and a reorder probability), its delays in the
network's clock. All randomness comes from one seeded numpy ``Generator``,
and ties are broken by a counter, so a run is a pure function of the seed
and the inputs.

Each node's next deadline (``Node.get_timer``) is read for every node when
``advance_to`` starts, then again only for the node that just received a
datagram or handled a timer: a node's deadline may change through its own
inputs, or through calls the caller makes between two ``advance_to`` calls,
not through another node's traffic.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from protocol.links.impairment import PERFECT, Impairment, ImpairmentCounters, LinkProfile
from protocol.node import Address, Node

__all__ = ["PERFECT", "LinkCounters", "LinkProfile", "LockstepNetwork"]

_MIN_STEP_S = 1e-6


@dataclass
class LinkCounters(ImpairmentCounters):
    delivered: int = 0
    undeliverable: int = 0  # destination address has no node


@dataclass
class _Attachment:
    node: Node
    address: Address
    outputs: tuple[Address, ...]
    next_timer_check_s: float = -np.inf
    #: The node's next deadline as last read (inf: none), floored at ``next_timer_check_s``.
    deadline_s: float = np.inf

    def refresh(self) -> None:
        deadline = self.node.get_timer()
        self.deadline_s = (
            np.inf if deadline is None else max(float(deadline), self.next_timer_check_s)
        )


class LockstepNetwork:
    """Nodes at addresses, a clock, and seeded impairments; see the module docstring."""

    def __init__(
        self,
        seed: int | np.random.Generator = 0,
        *,
        default_profile: LinkProfile = PERFECT,
        start_s: float = 0.0,
    ) -> None:
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.default_profile = default_profile
        self.now_s = start_s
        self.counters = LinkCounters()
        self.impairment = Impairment(self.rng, counters=self.counters)
        self._nodes: dict[Address, _Attachment] = {}
        self._profiles: dict[tuple[Address, Address], LinkProfile] = {}
        self._queue: list[tuple[float, int, Address, Address, bytes]] = []
        self._tiebreak = 0

    # -- topology ----------------------------------------------------------------
    def attach(self, node: Node, address: Address, outputs: Iterable[Address] = ()) -> None:
        """Put ``node`` at ``address``; unaddressed sends also go to ``outputs``."""
        if address in self._nodes:
            raise ValueError(f"address {address} already taken")
        self._nodes[address] = _Attachment(node, address, tuple(outputs))

    def node_at(self, address: Address) -> Node:
        return self._nodes[address].node

    def set_profile(
        self, src: Address, dst: Address, profile: LinkProfile, *, both_ways: bool = True
    ) -> None:
        """Impairments from ``src`` to ``dst`` (and back, unless ``both_ways`` is False)."""
        self._profiles[(src, dst)] = profile
        if both_ways:
            self._profiles[(dst, src)] = profile

    def profile(self, src: Address, dst: Address) -> LinkProfile:
        return self._profiles.get((src, dst), self.default_profile)

    # -- time ----------------------------------------------------------------------
    def flush(self) -> None:
        """Take what every node queued (outside a delivery or timer) and put it on the wire."""
        for att in self._nodes.values():
            self._pump(att)

    def advance_to(self, t_s: float) -> None:
        """Process every delivery and timer up to and including ``t_s``; the clock ends at it."""
        if t_s < self.now_s:
            raise ValueError(f"time runs forward: {t_s} < {self.now_s}")
        self.flush()
        # Deadlines are read once here (the caller may have touched any node since)
        # and then again only for the node that just received or handled a timer.
        for attached in self._nodes.values():
            attached.refresh()
        while True:
            t_next, att = self._next_timer()
            t_deliver = self._queue[0][0] if self._queue else np.inf
            if min(t_next, t_deliver) > t_s:
                break
            if t_deliver <= t_next:
                t, _, src, dst, data = heapq.heappop(self._queue)
                self.now_s = max(self.now_s, t)
                target = self._nodes.get(dst)
                if target is None:
                    self.counters.undeliverable += 1
                    continue
                self.counters.delivered += 1
                target.node.receive_datagram(data, src, self.now_s)
                self._pump(target)
                target.refresh()
            else:
                assert att is not None
                self.now_s = max(self.now_s, t_next)
                att.node.handle_timer(self.now_s)
                self._pump(att)
                deadline = att.node.get_timer()
                if deadline is not None and deadline <= self.now_s:
                    # A service that does not move its deadline must not spin the loop.
                    att.next_timer_check_s = self.now_s + _MIN_STEP_S
                att.refresh()
        self.now_s = t_s

    def run_until(
        self, predicate: Callable[[], bool], deadline_s: float, step_s: float = 0.01
    ) -> bool:
        """Advance by ``step_s`` until ``predicate()`` holds or ``deadline_s``; True if it held."""
        if step_s <= 0:
            raise ValueError("step_s must be positive")
        self.flush()
        while not predicate():
            if self.now_s >= deadline_s:
                return False
            self.advance_to(min(self.now_s + step_s, deadline_s))
        return True

    def run_for(self, duration_s: float) -> None:
        self.advance_to(self.now_s + duration_s)

    # -- internals -------------------------------------------------------------
    def _next_timer(self) -> tuple[float, _Attachment | None]:
        best, best_att = np.inf, None
        for att in self._nodes.values():
            if att.deadline_s < best:
                best, best_att = att.deadline_s, att
        return float(best), best_att

    def _pump(self, att: _Attachment) -> None:
        out = att.node.datagrams_to_send(self.now_s)
        if not out:
            return
        for data, dest in out:
            if dest is None:
                for addr in att.node.broadcast_addresses(att.outputs, self.now_s):
                    self._transmit(att.address, addr, data)
            else:
                self._transmit(att.address, dest, data)

    def _transmit(self, src: Address, dst: Address, data: bytes) -> None:
        for delay in self.impairment.delays_s(self.profile(src, dst)):
            self._tiebreak += 1
            heapq.heappush(self._queue, (self.now_s + delay, self._tiebreak, src, dst, data))
