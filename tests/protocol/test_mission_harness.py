"""Shared test harness for the mission transfer tests (and the tests of the harness).

``Wire`` carries messages between the GCS and the vehicle as real MAVLink 2
frames (the project's ``Codec``), so what a service receives has the source
ids and wire precision of a real message. ``LossyLink`` runs a client and a
server against each other over a seeded lossy, duplicating, reordering,
delaying link with an explicit clock.
"""

from __future__ import annotations

import heapq
import random
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.mission_items import MissionItem
from protocol.service import Microservice

GCS_ID = (245, 190)
OTHER_GCS_ID = (246, 190)
VEHICLE_ID = (1, 1)


class Wire:
    """Frames messages with the sender's ids and decodes them on the other side."""

    def __init__(self) -> None:
        self.codecs = {ids: Codec(*ids) for ids in (GCS_ID, OTHER_GCS_ID, VEHICLE_ID)}
        self._rx = Codec(0, 0)

    def carry(self, msg: MAVLinkMessage, sender: tuple[int, int]) -> MAVLinkMessage:
        frame = self.codecs[sender].encode(msg)
        (out,) = self._rx.decode_datagram(frame)
        return out

    def from_gcs(self, msg: MAVLinkMessage) -> MAVLinkMessage:
        return self.carry(msg, GCS_ID)

    def from_other_gcs(self, msg: MAVLinkMessage) -> MAVLinkMessage:
        return self.carry(msg, OTHER_GCS_ID)

    def from_vehicle(self, msg: MAVLinkMessage) -> MAVLinkMessage:
        return self.carry(msg, VEHICLE_ID)


def of_type(msgs: Iterable[MAVLinkMessage], kind: str) -> list[MAVLinkMessage]:
    return [m for m in msgs if m.get_type() == kind]


def make_items(n: int, *, current: int = 0) -> list[MissionItem]:
    """``n`` distinct waypoints near the project's origin (55.8721 N, -4.2882 E)."""
    return [
        MissionItem.waypoint(
            i,
            55.8721 + 0.001 * i,
            -4.2882 + 0.0007 * (i % 17),
            100.0 + i,
            acceptance_radius_m=200.0,
            current=(i == current),
        )
        for i in range(n)
    ]


@dataclass(order=True)
class _InFlight:
    at_s: float
    order: int
    to_server: bool = field(compare=False)
    frame: bytes = field(compare=False)


class LossyLink:
    """A GCS-side and a vehicle-side service over a seeded lossy datagram link.

    Every message is framed by the sender's codec; each datagram is lost
    with probability ``loss``, duplicated with ``duplicate``, and delivered
    after ``latency_s`` plus up to ``jitter_s`` (so datagrams overtake each
    other). Time only moves when nothing is due.
    """

    def __init__(
        self,
        client: Microservice,
        server: Microservice,
        *,
        seed: int = 0,
        loss: float = 0.0,
        duplicate: float = 0.0,
        latency_s: float = 0.005,
        jitter_s: float = 0.0,
    ) -> None:
        self.client = client
        self.server = server
        self.rng = random.Random(seed)
        self.loss = loss
        self.duplicate = duplicate
        self.latency_s = latency_s
        self.jitter_s = jitter_s
        self.gcs_codec = Codec(*GCS_ID)
        self.vehicle_codec = Codec(*VEHICLE_ID)
        self.rx_vehicle = Codec(*VEHICLE_ID)
        self.rx_gcs = Codec(*GCS_ID)
        self.now_s = 0.0
        self._flight: list[_InFlight] = []
        self._order = 0
        self.sent = 0
        self.lost = 0
        self.client_events: list[Any] = []
        self.server_events: list[Any] = []

    def _post(self, frame: bytes, to_server: bool) -> None:
        self.sent += 1
        if self.rng.random() < self.loss:
            self.lost += 1
            return
        copies = 2 if self.rng.random() < self.duplicate else 1
        for _ in range(copies):
            delay = self.latency_s + self.rng.random() * self.jitter_s
            self._order += 1
            heapq.heappush(
                self._flight, _InFlight(self.now_s + delay, self._order, to_server, frame)
            )

    def _drain(self) -> None:
        for msg in self.client.take_messages():
            self._post(self.gcs_codec.encode(msg), True)
        for msg in self.server.take_messages():
            self._post(self.vehicle_codec.encode(msg), False)
        self.client_events.extend(self.client.take_events())
        self.server_events.extend(self.server.take_events())

    def run(self, done: Callable[[], bool], max_s: float = 600.0) -> float:
        """Step until ``done()`` or ``max_s`` of simulated time passed; returns the time."""
        limit = self.now_s + max_s
        self._drain()
        while not done():
            times = [t for t in (self.client.get_timer(), self.server.get_timer()) if t is not None]
            if self._flight:
                times.append(self._flight[0].at_s)
            if not times:
                break
            t = max(min(times), self.now_s)
            if t > limit:
                break
            self.now_s = t
            while self._flight and self._flight[0].at_s <= t:
                d = heapq.heappop(self._flight)
                if d.to_server:
                    for msg in self.rx_vehicle.decode_datagram(d.frame):
                        self.server.handle_message(msg, t)
                else:
                    for msg in self.rx_gcs.decode_datagram(d.frame):
                        self.client.handle_message(msg, t)
                self._drain()
            for service in (self.client, self.server):
                deadline = service.get_timer()
                if deadline is not None and deadline <= t:
                    service.handle_timer(t)
            self._drain()
        return self.now_s


# -- tests of the harness itself -------------------------------------------------------
def test_wire_stamps_the_senders_ids_on_what_it_carries() -> None:
    wire = Wire()
    msg = wire.from_gcs(mavlink.MAVLink_mission_count_message(1, 1, 3, 0))
    assert (msg.get_srcSystem(), msg.get_srcComponent()) == GCS_ID
    assert msg.count == 3
    back = wire.from_vehicle(mavlink.MAVLink_mission_ack_message(245, 190, 0, 0))
    assert (back.get_srcSystem(), back.get_srcComponent()) == VEHICLE_ID


def test_lossy_link_is_reproducible_from_its_seed() -> None:
    def losses(seed: int) -> list[bool]:
        link = LossyLink(Microservice(), Microservice(), seed=seed, loss=0.5)
        out = []
        for _ in range(32):
            before = link.lost
            link._post(b"x", True)
            out.append(link.lost > before)
        return out

    assert losses(3) == losses(3)
    assert losses(3) != losses(4)
