"""Real loopback UDP: this package's mission client and server complete a mission round trip."""

from __future__ import annotations

import asyncio
import socket
import time
from collections.abc import Awaitable, Callable
from typing import Any

import pytest

from protocol.codec import Codec
from protocol.commands import CommandServer
from protocol.dialect_module import mavlink
from protocol.heartbeat import HeartbeatEmitter
from protocol.links.udp import UdpEndpoint
from protocol.mission_client import (
    CurrentReported,
    MissionClient,
    MissionResult,
    Operation,
    TransferDone,
)
from protocol.mission_items import MissionItem
from protocol.mission_server import CurrentChanged, MissionCleared, MissionReplaced, MissionServer
from protocol.node import Node

pytestmark = pytest.mark.integration
LOOPBACK = "127.0.0.1"


def run(coro: Awaitable[Any], timeout_s: float = 30.0) -> Any:
    async def bounded() -> Any:
        return await asyncio.wait_for(coro, timeout_s)

    return asyncio.run(bounded())


def waypoints(n: int) -> list[MissionItem]:
    return [
        MissionItem.waypoint(
            i, 55.8721 + 0.0005 * i, -4.2882 - 0.0003 * i, 1228.65, acceptance_radius_m=200.0,
            current=i == 0,
        )
        for i in range(n)
    ]  # fmt: skip


class Gcs:
    """A GCS node holding one mission client, and what the client reported."""

    def __init__(self, system_id: int = 245) -> None:
        self.client = MissionClient(1, 1, own_system_id=system_id, own_component_id=190)
        self.node = Node(system_id, 190, [self.client])
        self.events: list[Any] = []
        self.endpoint: UdpEndpoint | None = None

    def now(self) -> float:
        assert self.endpoint is not None
        return self.endpoint.clock()

    def start(self, op: Callable[[MissionClient, float], int]) -> int:
        assert self.endpoint is not None
        token = op(self.client, self.now())
        self.endpoint.wake()
        return token

    async def result(self, token: int, timeout_s: float = 10.0) -> TransferDone:
        deadline = time.monotonic() + timeout_s
        while True:
            self.events += self.client.take_events()
            for e in self.events:
                if isinstance(e, TransferDone) and e.token == token:
                    return e
            if time.monotonic() > deadline:
                raise AssertionError(f"operation {token} did not end in {timeout_s} s")
            await asyncio.sleep(0.01)


def test_mission_round_trip_between_our_client_and_server_over_loopback_udp() -> None:
    async def scenario() -> None:
        server = MissionServer(1, 1)
        commands = CommandServer(set_mission_current=server.do_set_mission_current)
        vehicle = Node(1, 1, [HeartbeatEmitter(), commands, server])
        gcs = Gcs()
        async with (
            await UdpEndpoint.open(vehicle, LOOPBACK, 0) as v_end,
            await UdpEndpoint.open(gcs.node, LOOPBACK, 0, outputs=[v_end.local_address]) as g_end,
        ):
            gcs.endpoint = g_end
            items = waypoints(60)
            up = await gcs.result(gcs.start(lambda c, t: c.upload(items, t)))
            assert up.result is MissionResult.SUCCESS
            assert server.items == tuple(items)
            down = await gcs.result(gcs.start(lambda c, t: c.download(t)))
            assert down.ok and down.items == tuple(items)
            cur = await gcs.result(gcs.start(lambda c, t: c.set_current(7, t)))
            assert cur.ok and server.current == 7
            assert any(isinstance(e, CurrentReported) and e.seq == 7 for e in gcs.events)
            cleared = await gcs.result(gcs.start(lambda c, t: c.clear(t)))
            assert cleared.operation is Operation.CLEAR and cleared.ok
            assert server.items == ()
            again = await gcs.result(gcs.start(lambda c, t: c.download(t)))
            assert again.ok and again.items == ()
            events = vehicle.take_events()
            assert [type(e) for e in events if not hasattr(e, "command")] == [
                MissionReplaced,
                CurrentChanged,
                MissionCleared,
            ]
            assert v_end.counters.handler_errors == g_end.counters.handler_errors == 0

    run(scenario())


def test_a_second_gcs_is_denied_while_the_first_uploads_over_udp() -> None:
    async def scenario() -> None:
        server = MissionServer(1, 1, item_timeout_s=0.5)
        vehicle = Node(1, 1, [server])
        second = Gcs(246)
        async with await UdpEndpoint.open(vehicle, LOOPBACK, 0) as v_end:
            # The first GCS announces a mission, sends its first item and then says
            # nothing more (an opening with no item yet would give way: see
            # test_mission_server's an_upload_no_item_of_which_came_gives_way...).
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as first:
                first.bind((LOOPBACK, 0))
                first.setblocking(False)
                codec = Codec(245, 190)
                count = mavlink.MAVLink_mission_count_message(1, 1, 5, 0)
                first.sendto(codec.encode(count), v_end.local_address)
                first.sendto(codec.encode(waypoints(5)[0].to_message(1, 1)), v_end.local_address)
                deadline = time.monotonic() + 5.0
                asked: list[int] = []
                while 1 not in asked:  # the vehicle took item 0 and asks for item 1
                    assert time.monotonic() < deadline, "the vehicle never took item 0"
                    try:
                        reply = first.recv(300)
                    except BlockingIOError:
                        await asyncio.sleep(0.01)
                        continue
                    asked += [
                        msg.seq
                        for msg in Codec(0, 0).decode_datagram(reply)
                        if msg.get_type() == "MISSION_REQUEST_INT"
                    ]
                async with await UdpEndpoint.open(
                    second.node, LOOPBACK, 0, outputs=[v_end.local_address]
                ) as b:
                    second.endpoint = b
                    token = second.start(lambda c, t: c.upload(waypoints(2), t))
                    denied = await second.result(token)
                    assert denied.result is MissionResult.DENIED
                    assert denied.mav_result == mavlink.MAV_MISSION_DENIED
                    assert server.items == () and server.uploading

    run(scenario())
