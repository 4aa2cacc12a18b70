"""MAVSDK (the ``mavsdk`` PyPI package, MissionRaw) against a vehicle built from this package.

The vehicle is a Node with a heartbeat, a command server (AUTOPILOT_VERSION with
MISSION_INT, MAV_CMD_DO_SET_MISSION_CURRENT) and the mission server, on a real
loopback UDP endpoint served by an asyncio loop in a background thread.
MAVSDK's own C++ core runs in-process (no separate mavsdk_server).
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest

from protocol.commands import CommandServer
from protocol.dialect_module import mavlink
from protocol.heartbeat import HeartbeatEmitter
from protocol.links.udp import UdpEndpoint
from protocol.mission_items import MissionItem
from protocol.mission_server import MissionServer
from protocol.node import Node
from tests.fleet_process import free_udp_port

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw.mission_raw import (  # noqa: E402
    MissionItem as RawItem,
)
from mavsdk.plugins.mission_raw.mission_raw import (  # noqa: E402
    MissionRaw,
    MissionRawError,
    MissionRawResult,
)

pytestmark = pytest.mark.peer
LOOPBACK = "127.0.0.1"


@dataclass
class Vehicle:
    """Vehicle 1 on a loopback UDP port, pumped by its own thread's event loop."""

    outputs: list[tuple[str, int]] = field(default_factory=list)
    server: MissionServer = field(default_factory=lambda: MissionServer(1, 1))
    port: int = 0
    errors: list[int] = field(default_factory=list)
    _stop: threading.Event = field(default_factory=threading.Event)
    _ready: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    def start(self) -> None:
        self._thread = threading.Thread(target=lambda: asyncio.run(self._main()), daemon=True)
        self._thread.start()
        assert self._ready.wait(5.0), "vehicle endpoint did not open"

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)

    async def _main(self) -> None:
        commands = CommandServer(set_mission_current=self.server.do_set_mission_current)
        node = Node(1, 1, [HeartbeatEmitter(), commands, self.server])
        async with await UdpEndpoint.open(node, LOOPBACK, 0, outputs=self.outputs) as ep:
            self.port = ep.local_address[1]
            self._ready.set()
            while not self._stop.is_set():
                await asyncio.sleep(0.02)
            self.errors.append(ep.counters.handler_errors)


def connect(url: str) -> tuple[Any, MissionRaw]:
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    sdk = mavsdk.Mavsdk(config)
    sdk.add_any_connection(url)
    system = sdk.first_autopilot(10.0)
    assert system is not None, f"MAVSDK found no autopilot on {url}"
    return sdk, MissionRaw(system)


@pytest.fixture
def vehicle() -> Iterator[Vehicle]:
    v = Vehicle()
    v.start()
    yield v
    v.stop()
    assert v.errors == [0], "a service raised while serving MAVSDK"


def raw_items(n: int) -> list[RawItem]:
    return [
        RawItem(
            i, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_NAV_WAYPOINT,
            int(i == 0), 1, 0.0, 200.0, 0.0, math.nan,
            558721000 + 5000 * i, -42882000 - 3000 * i, 1228.65, 0,
        )
        for i in range(n)
    ]  # fmt: skip


def as_ours(item: RawItem) -> MissionItem:
    return MissionItem(
        item.seq, item.frame, item.command, item.current, item.autocontinue,
        item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z,
        item.mission_type,
    )  # fmt: skip


def test_mavsdk_uploads_and_downloads_a_mission_udpout(vehicle: Vehicle) -> None:
    sdk, mission = connect(f"udpout://{LOOPBACK}:{vehicle.port}")
    try:
        items = raw_items(40)
        assert mission.upload_mission(items) == MissionRawResult.SUCCESS
        assert vehicle.server.items == tuple(as_ours(i) for i in items)
        got = mission.download_mission()
        assert [as_ours(i) for i in got] == [as_ours(i) for i in items]
    finally:
        sdk.destroy()


def test_mavsdk_sets_the_current_item_and_clears_the_mission(vehicle: Vehicle) -> None:
    sdk, mission = connect(f"udpout://{LOOPBACK}:{vehicle.port}")
    try:
        mission.upload_mission(raw_items(5))
        mission.set_current_mission_item(3)
        deadline = time.monotonic() + 5.0
        while vehicle.server.current != 3:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        assert [i.current for i in mission.download_mission()] == [0, 0, 0, 1, 0]
        mission.clear_mission()
        assert vehicle.server.items == ()
        assert mission.download_mission() == []
    finally:
        sdk.destroy()


def test_mavsdk_upload_of_an_item_the_vehicle_cannot_fly_is_refused(vehicle: Vehicle) -> None:
    sdk, mission = connect(f"udpout://{LOOPBACK}:{vehicle.port}")
    try:
        mission.upload_mission(raw_items(3))
        before = vehicle.server.items
        bad = raw_items(3)
        bad[2].command = mavlink.MAV_CMD_NAV_LAND
        with pytest.raises(MissionRawError) as refused:
            mission.upload_mission(bad)
        assert refused.value.result == MissionRawResult.UNSUPPORTED
        assert vehicle.server.items == before  # the old mission stays
    finally:
        sdk.destroy()


def test_mavsdk_listening_udpin_is_fed_by_the_vehicles_output() -> None:
    port = free_udp_port()
    v = Vehicle(outputs=[(LOOPBACK, port)])
    v.server.load([as_ours(i) for i in raw_items(12)])
    v.start()
    try:
        sdk, mission = connect(f"udpin://{LOOPBACK}:{port}")
        try:
            got = mission.download_mission()
            assert tuple(as_ours(i) for i in got) == v.server.items
        finally:
            sdk.destroy()
    finally:
        v.stop()
    assert v.errors == [0]
