"""Lockstep network: explicit clock, seeded loss/duplication/reordering/latency, determinism."""

from __future__ import annotations

import pytest

from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.heartbeat import HeartbeatEmitter, LinkWatchdog
from protocol.links.lockstep import LinkProfile, LockstepNetwork
from protocol.node import Node
from protocol.service import Microservice

A, B, C = ("10.0.0.1", 1), ("10.0.0.2", 2), ("10.0.0.3", 3)  # names only: nothing leaves memory


class Counter(Microservice):
    """Sends a numbered SYSTEM_TIME every ``period_s``; records what arrives, and when."""

    def __init__(self, period_s: float | None = None, count: int = 0) -> None:
        super().__init__()
        self.period_s, self.left, self.next_s = period_s, count, 0.0
        self.arrivals: list[tuple[float, int, int]] = []  # (time, src sysid, number)
        self.n = 0

    def handle_system_time(self, msg: MAVLinkMessage, now_s: float) -> None:
        self.arrivals.append((now_s, msg.get_srcSystem(), msg.time_boot_ms))

    def get_timer(self) -> float | None:
        return self.next_s if self.period_s is not None and self.left > 0 else None

    def handle_timer(self, now_s: float) -> None:
        assert self.period_s is not None
        self._send(mavlink.MAVLink_system_time_message(0, self.n))
        self.n += 1
        self.left -= 1
        self.next_s = now_s + self.period_s


def two_nodes(profile: LinkProfile, seed: int = 0, count: int = 200) -> tuple:
    net = LockstepNetwork(seed, default_profile=profile)
    sender, receiver = Counter(0.01, count), Counter()
    net.attach(Node(1, 1, [sender]), A, outputs=[B])
    net.attach(Node(2, 1, [receiver]), B)
    return net, sender, receiver


def test_perfect_link_delivers_everything_in_order_after_the_latency() -> None:
    net, _, receiver = two_nodes(LinkProfile(latency_s=0.25), count=10)
    net.advance_to(0.2)
    assert receiver.arrivals == []
    net.advance_to(1.0)
    assert [n for _, _, n in receiver.arrivals] == list(range(10))
    assert receiver.arrivals[0][0] == pytest.approx(0.25)
    assert net.now_s == 1.0


def test_loss_drops_about_its_share() -> None:
    net, _, receiver = two_nodes(LinkProfile(loss=0.3), count=1000)
    net.advance_to(20.0)
    assert 600 < len(receiver.arrivals) < 800
    assert net.counters.lost + net.counters.delivered == 1000


def test_duplication_delivers_some_twice_and_the_node_drops_the_repeats() -> None:
    net, _, receiver = two_nodes(LinkProfile(duplicate=0.2), count=500)
    net.advance_to(10.0)
    twice = net.counters.delivered - 500
    assert 50 < twice < 150 and net.counters.duplicated == twice
    assert net.node_at(B).counters.duplicates == twice
    assert [n for _, _, n in receiver.arrivals] == list(range(500))


def test_reordering_lets_later_datagrams_overtake() -> None:
    net, _, receiver = two_nodes(LinkProfile(reorder=0.3, reorder_delay_s=0.05), count=300)
    net.advance_to(10.0)
    numbers = [n for _, _, n in receiver.arrivals]
    assert sorted(numbers) == list(range(300)) and numbers != sorted(numbers)


def test_same_seed_same_run_other_seed_other_run() -> None:
    profile = LinkProfile(loss=0.2, duplicate=0.1, reorder=0.2, latency_s=0.01, jitter_s=0.02)

    def trace(seed: int) -> list:
        net, _, receiver = two_nodes(profile, seed)
        net.advance_to(5.0)
        return receiver.arrivals

    assert trace(11) == trace(11)
    assert trace(11) != trace(12)


def test_profiles_are_per_direction() -> None:
    net = LockstepNetwork(0)
    ping, pong = Counter(0.01, 100), Counter(0.01, 100)
    net.attach(Node(1, 1, [ping]), A, outputs=[B])
    net.attach(Node(2, 1, [pong]), B, outputs=[A])
    net.set_profile(A, B, LinkProfile(loss=1.0), both_ways=False)
    net.advance_to(2.0)
    assert pong.arrivals == [] and len(ping.arrivals) == 100


def test_unaddressed_datagrams_reach_outputs_and_heard_peers() -> None:
    net = LockstepNetwork(0)
    hub, left, right = Counter(0.5, 4), Counter(), Counter(0.5, 1)
    net.attach(Node(1, 1, [hub]), A, outputs=[B])
    net.attach(Node(2, 1, [left]), B)
    net.attach(Node(3, 1, [right]), C, outputs=[A])  # the hub hears C, then answers it too
    net.advance_to(2.0)
    assert [n for _, _, n in left.arrivals] == [0, 1, 2, 3]
    assert [n for _, _, n in right.arrivals] == [1, 2, 3]  # its first beat reached A at t=0


def test_run_until_stops_when_the_predicate_holds() -> None:
    net, _, receiver = two_nodes(LinkProfile(latency_s=0.1))
    assert net.run_until(lambda: len(receiver.arrivals) >= 5, deadline_s=10.0, step_s=0.01)
    assert net.now_s == pytest.approx(0.15, abs=0.011)
    assert not net.run_until(lambda: False, deadline_s=0.5)
    assert net.now_s == 0.5


def test_heartbeats_and_watchdog_over_lockstep_see_loss_and_recovery() -> None:
    net = LockstepNetwork(0)
    vehicle = Node(1, 1, [HeartbeatEmitter()])
    watchdog = LinkWatchdog()
    gcs = Node(255, 190, [watchdog])
    net.attach(vehicle, A, outputs=[B])
    net.attach(gcs, B)
    net.advance_to(5.0)
    net.set_profile(A, B, LinkProfile(loss=1.0))
    net.advance_to(12.0)
    net.set_profile(A, B, LinkProfile())
    net.advance_to(15.0)
    kinds = [(type(e).__name__, round(e.now_s, 3)) for e in gcs.take_events()]
    assert kinds == [("PeerFound", 0.0), ("PeerLost", 8.0), ("PeerFound", 13.0)]


def test_time_never_runs_backwards() -> None:
    net = LockstepNetwork(0)
    net.advance_to(1.0)
    with pytest.raises(ValueError):
        net.advance_to(0.5)


def test_garbage_in_flight_is_counted_by_the_receiver() -> None:
    net = LockstepNetwork(0)
    node = Node(2, 1, [Counter()])
    net.attach(node, B)
    net._transmit(A, B, b"\x00\x01garbage")
    net._transmit(A, B, Codec(1, 1).encode(mavlink.MAVLink_system_time_message(0, 5)))
    net.advance_to(0.1)
    assert node.counters.bad >= 1 and node.counters.received == 1
