"""Real loopback UDP: our GCS and vehicle nodes, garbage on the wire, and a plain pymavlink peer."""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import sys
import time
from collections.abc import Awaitable, Callable
from typing import Any

import pytest

from protocol.codec import Codec
from protocol.commands import AutopilotInfo, CommandClient, CommandResult, CommandServer
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.heartbeat import HeartbeatEmitter, LinkWatchdog, PeerFound
from protocol.links.impairment import Impairment, LinkProfile
from protocol.links.udp import EndpointGroup, UdpEndpoint, parse_host_port
from protocol.node import Node
from protocol.params import (
    PARAM_CAPABILITIES,
    ParamClient,
    ParamListDone,
    ParamServer,
    ParamSetDone,
    ParamSetResult,
    ParamStore,
)
from protocol.service import Microservice
from protocol.streams import StreamScheduler

pytestmark = pytest.mark.integration
m = mavlink
LOOPBACK = "127.0.0.1"


def run(coro: Awaitable[Any], timeout_s: float = 20.0) -> Any:
    async def bounded() -> Any:
        return await asyncio.wait_for(coro, timeout_s)

    return asyncio.run(bounded())


async def wait_for(pred: Callable[[], bool], timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError("condition not met in time")
        await asyncio.sleep(0.01)


def vehicle_node() -> tuple[Node, ParamServer]:
    store = ParamStore()
    store.add("ACCEPT_RADIUS_M", 200.0, min_value=10.0, max_value=1000.0)
    store.add("SCAN_RADIUS_M", 250.0)
    params = ParamServer(store)
    info = AutopilotInfo(capabilities=AutopilotInfo().capabilities | PARAM_CAPABILITIES, uid=1)
    return Node(1, 1, [HeartbeatEmitter(), CommandServer(info), params]), params


class EventLog:
    def __init__(self, node: Node) -> None:
        self.node = node
        self.events: list[Any] = []

    def of(self, kind: type) -> list:
        self.events.extend(self.node.take_events())
        return [e for e in self.events if isinstance(e, kind)]


def test_parse_host_port() -> None:
    assert parse_host_port("127.0.0.1:14550") == ("127.0.0.1", 14550)
    with pytest.raises(ValueError, match="HOST:PORT"):
        parse_host_port("localhost")


def test_gcs_and_vehicle_exchange_heartbeats_commands_and_params() -> None:
    async def scenario() -> None:
        vnode, params = vehicle_node()
        vehicle = await UdpEndpoint.open(vnode, LOOPBACK, 0)
        commands, param_client = CommandClient(timeout_s=0.3), ParamClient(1, timeout_s=0.3)
        gnode = Node(
            255, 190,
            [HeartbeatEmitter(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID), LinkWatchdog(),
             commands, param_client],
        )  # fmt: skip
        gcs = await UdpEndpoint.open(gnode, LOOPBACK, 0, outputs=[vehicle.local_address])
        log = EventLog(gnode)
        try:
            await wait_for(lambda: any(e.system_id == 1 for e in log.of(PeerFound)))
            token = commands.send_long(1, 1, m.MAV_CMD_REQUEST_MESSAGE, [148], now_s=gcs.clock())
            unknown = commands.send_long(1, 1, m.MAV_CMD_DO_FLIGHTTERMINATION, now_s=gcs.clock())
            param_client.request_list(gcs.clock())
            gcs.wake()
            await wait_for(lambda: token in commands.results and unknown in commands.results)
            assert commands.results[token].result is CommandResult.ACCEPTED
            assert commands.results[unknown].result is CommandResult.UNSUPPORTED
            await wait_for(lambda: bool(log.of(ParamListDone)))
            (listed,) = log.of(ParamListDone)
            assert listed.complete and listed.params["SCAN_RADIUS_M"] == 250.0
            param_client.set("ACCEPT_RADIUS_M", 150.0, gcs.clock())
            gcs.wake()
            await wait_for(lambda: bool(log.of(ParamSetDone)))
            assert log.of(ParamSetDone)[0].result is ParamSetResult.ACCEPTED
            assert params.store["ACCEPT_RADIUS_M"] == 150.0
            # The vehicle answered the GCS it heard, and the GCS heard only the vehicle.
            assert vnode.recent_peers() == [gcs.local_address]
            assert vehicle.counters.bad_datagrams == 0 and gcs.counters.handler_errors == 0
        finally:
            await gcs.close()
            await vehicle.close()

    run(scenario())


def test_garbage_datagrams_are_counted_and_dropped_while_the_endpoint_keeps_serving() -> None:
    async def scenario() -> None:
        vnode, _ = vehicle_node()
        vehicle = await UdpEndpoint.open(vnode, LOOPBACK, 0)
        commands = CommandClient(timeout_s=0.3)
        gnode = Node(255, 190, [commands])
        gcs = await UdpEndpoint.open(gnode, LOOPBACK, 0, outputs=[vehicle.local_address])
        try:
            good = Codec(255, 190).encode(m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
            garbage = [b"\x00" * 50, b"\xfd\xff\x00garbage", good[:-3], bytes(range(256))]
            for data in garbage:
                gcs.sendto(data, vehicle.local_address)
            await wait_for(lambda: vehicle.counters.datagrams_received >= len(garbage))
            # The two that end inside a frame wait as the sender's tail for the rest
            # (a serial bridge cuts frames); the next datagram shows them garbage.
            assert vehicle.counters.bad_datagrams == 2
            assert vnode.counters.received == 0 and vnode.counters.bad >= 3
            token = commands.send_long(1, 1, m.MAV_CMD_REQUEST_MESSAGE, [148], now_s=gcs.clock())
            gcs.wake()
            await wait_for(lambda: token in commands.results)
            assert commands.results[token].accepted
        finally:
            await gcs.close()
            await vehicle.close()
        await vehicle.close()  # closing twice is harmless

    run(scenario())


def test_an_impaired_endpoint_delays_duplicates_and_drops_what_it_sends_and_receives() -> None:
    def drain(sock: socket.socket) -> int:
        count = 0
        with contextlib.suppress(BlockingIOError):
            while sock.recv(2048):
                count += 1
        return count

    async def scenario(profile: LinkProfile) -> list[tuple[int, int]]:
        """(datagrams the node got, datagrams the peer got) before and after the latency."""
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
            peer.bind((LOOPBACK, 0))
            peer.setblocking(False)
            node = Node(1, 1, [HeartbeatEmitter(rate_hz=20.0)])
            endpoint = await UdpEndpoint.open(
                node, LOOPBACK, 0, outputs=[peer.getsockname()], impairment=Impairment(1, profile)
            )
            try:
                for _ in range(10):
                    peer.sendto(b"\x00" * 20, endpoint.local_address)
                seen = []
                for wait_s in (0.1, 0.6):
                    await asyncio.sleep(wait_s)
                    seen.append((node.counters.datagrams_received, drain(peer)))
                assert endpoint.counters.datagrams_received == 10
                return seen
            finally:
                await endpoint.close()

    (early, late) = run(scenario(LinkProfile(duplicate=1.0, latency_s=0.3)))
    assert early == (0, 0)  # nothing either way before the latency
    assert late[0] == 20 and late[1] >= 2 * 5  # each of the ten twice; heartbeats twice
    assert run(scenario(LinkProfile(loss=1.0))) == [(0, 0), (0, 0)]


def test_simulated_clock_with_a_time_scale_speeds_the_timers_up() -> None:
    async def scenario() -> None:
        t0 = time.monotonic()

        def sim_clock() -> float:
            return (time.monotonic() - t0) * 20.0  # 20x faster than the wall clock

        beats = LinkWatchdog()
        gcs = await UdpEndpoint.open(Node(255, 190, [beats]), LOOPBACK, 0)
        vehicle = await UdpEndpoint.open(
            Node(1, 1, [HeartbeatEmitter()]), LOOPBACK, 0, outputs=[gcs.local_address],
            clock=sim_clock, time_scale=20.0,
        )  # fmt: skip
        counter = Codec(0, 0)
        seen: list[float] = []
        original = gcs.node.receive_datagram

        def spy(data: bytes, addr: Any, now_s: float) -> None:
            seen.extend(now_s for _ in counter.decode_datagram(data))
            original(data, addr, now_s)

        gcs.node.receive_datagram = spy  # type: ignore[method-assign]
        try:
            await asyncio.sleep(0.5)  # 10 simulated seconds: about 10 heartbeats
        finally:
            await vehicle.close()
            await gcs.close()
        assert 7 <= len(seen) <= 12

    run(scenario())


def _gpi_streams() -> StreamScheduler:
    def build(_msg_id: int, now_s: float) -> MAVLinkMessage:
        return m.MAVLink_global_position_int_message(round(now_s * 1000), 0, 0, 0, 0, 0, 0, 0, 0)

    return StreamScheduler({m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0}, build)


def _drain(sock: socket.socket) -> list[tuple[int, int]]:
    """(sysid, time_boot_ms) of every GLOBAL_POSITION_INT waiting on ``sock``."""
    codec, out = Codec(0, 0), []
    while True:
        try:
            data = sock.recv(2048)
        except BlockingIOError:
            return out
        for msg in codec.decode_datagram(data):
            if msg.get_type() == "GLOBAL_POSITION_INT":
                out.append((msg.get_srcSystem(), msg.time_boot_ms))


def test_a_group_serves_every_node_from_one_loop_catching_up_within_its_window() -> None:
    async def scenario() -> None:
        now = [0.0]
        listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        listener.bind((LOOPBACK, 0))
        listener.setblocking(False)
        group = EndpointGroup(clock=lambda: now[0], max_catch_up_wall_s=1.0)
        try:
            for sysid in (1, 2):
                await group.open(
                    Node(sysid, 1, [_gpi_streams()]), LOOPBACK, 0,
                    outputs=[listener.getsockname()],
                )  # fmt: skip
            assert all(ep._task is None for ep in group.endpoints)  # no task per node
            assert group.serve(0.0) == pytest.approx(0.1)
            now[0] = 0.55  # woke late: each missed deadline is served at its own time
            assert group.serve(0.55) == pytest.approx(0.6)
            await asyncio.sleep(0.05)
            got = _drain(listener)
            for sysid in (1, 2):
                assert [t for s, t in got if s == sysid] == [0, 100, 200, 300, 400, 500]
            now[0] = 10.0  # a long stall: only the last second is caught up
            group.serve(10.0)
            await asyncio.sleep(0.05)
            got = _drain(listener)
            assert [t for s, t in got if s == 1] == list(range(9000, 10001, 100))
        finally:
            await group.close()
            listener.close()

    run(scenario())


class _Unencodable(Microservice):
    """Queues, with every heartbeat, a DISTANCE_SENSOR whose max_distance a uint16 cannot hold."""

    def __init__(self) -> None:
        super().__init__()
        self.next_s = 0.0

    def get_timer(self) -> float | None:
        return self.next_s

    def handle_timer(self, now_s: float) -> None:
        self._send(m.MAVLink_distance_sensor_message(0, 1, 200_000, 100, 0, 0, 0, 255))
        self.next_s += 1.0


def test_an_unencodable_message_over_udp_costs_only_itself_heartbeats_still_go_out() -> None:
    async def scenario() -> None:
        now = [0.0]
        listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        listener.bind((LOOPBACK, 0))
        listener.setblocking(False)
        group = EndpointGroup(clock=lambda: now[0])
        node = Node(1, 1, [HeartbeatEmitter(), _Unencodable()])
        try:
            ep = await group.open(node, LOOPBACK, 0, outputs=[listener.getsockname()])
            for t in range(4):  # each heartbeat is due with a bad message, in one flush
                now[0] = float(t)
                group.serve(now[0])
            await asyncio.sleep(0.05)
            codec, beats = Codec(0, 0), 0
            while True:
                try:
                    data = listener.recv(2048)
                except BlockingIOError:
                    break
                beats += sum(msg.get_type() == "HEARTBEAT" for msg in codec.decode_datagram(data))
            assert beats == 4
            assert node.counters.unencodable == 4 and ep.counters.handler_errors == 0
        finally:
            await group.close()
            listener.close()

    run(scenario())


def test_a_datagram_that_moves_a_deadline_earlier_ends_the_groups_sleep() -> None:
    async def scenario() -> None:
        t0 = time.monotonic()
        streams = StreamScheduler({m.MAVLINK_MSG_ID_VFR_HUD: 0.0})  # offered, off
        group = EndpointGroup()
        vehicle = await group.open(
            Node(1, 1, [CommandServer(streams=streams), streams]), LOOPBACK, 0
        )
        gcs = await UdpEndpoint.open(
            Node(255, 190, [CommandClient()]), LOOPBACK, 0, outputs=[vehicle.local_address]
        )
        try:
            assert group.serve(group.clock()) is None  # nothing to do: sleep long
            loop = asyncio.get_running_loop()
            asked = Codec(255, 190).encode(
                m.MAVLink_command_long_message(
                    1, 1, m.MAV_CMD_SET_MESSAGE_INTERVAL, 0, m.MAVLINK_MSG_ID_VFR_HUD,
                    100_000, 0, 0, 0, 0, 0,
                )
            )  # fmt: skip
            loop.call_later(0.1, gcs.sendto, asked, vehicle.local_address)
            await group.sleep(5.0, None)
            assert time.monotonic() - t0 < 2.0
            assert streams.rate_hz(m.MAVLINK_MSG_ID_VFR_HUD) == 10.0
        finally:
            await gcs.close()
            await group.close()

    run(scenario())


PYMAVLINK_PEER = r"""
import json, os, sys, time
os.environ["MAVLINK20"] = "1"          # pymavlink speaks MAVLink 1 unless told
from pymavlink import mavutil
port = int(sys.argv[1])
conn = mavutil.mavlink_connection(
    f"udpout:127.0.0.1:{port}", source_system=255, source_component=190, dialect="common"
)
ml = mavutil.mavlink
out = {"mavlink20": conn.mavlink20()}
deadline = time.time() + 8
hb = None
while hb is None and time.time() < deadline:
    conn.mav.heartbeat_send(ml.MAV_TYPE_GCS, ml.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
out["heartbeat"] = None if hb is None else {
    "type": hb.type, "autopilot": hb.autopilot, "sysid": hb.get_srcSystem(),
    "v2": hb.get_msgbuf()[0] == 0xFD,
}
conn.mav.command_long_send(1, 1, ml.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
got = {}
while len(got) < 2 and time.time() < deadline:
    msg = conn.recv_match(type=["AUTOPILOT_VERSION", "COMMAND_ACK"], blocking=True, timeout=0.5)
    if msg is not None:
        got[msg.get_type()] = msg
if "AUTOPILOT_VERSION" in got:
    out["capabilities"] = got["AUTOPILOT_VERSION"].capabilities
if "COMMAND_ACK" in got:
    out["ack"] = [got["COMMAND_ACK"].command, got["COMMAND_ACK"].result]
print(json.dumps(out))
"""


def test_plain_pymavlink_peer_sees_a_helicopter_and_its_capabilities() -> None:
    async def scenario() -> dict:
        vehicle = await UdpEndpoint.open(
            Node(1, 1, [HeartbeatEmitter(), CommandServer()]), LOOPBACK, 0
        )
        try:
            proc = await asyncio.create_subprocess_exec(
                sys.executable, "-c", PYMAVLINK_PEER, str(vehicle.local_address[1]),
                stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
            )  # fmt: skip
            try:
                stdout, stderr = await asyncio.wait_for(proc.communicate(), 15.0)
            except TimeoutError:
                proc.kill()
                await proc.wait()
                raise
            assert proc.returncode == 0, stderr.decode()
            return json.loads(stdout.decode().strip().splitlines()[-1])
        finally:
            await vehicle.close()

    out = run(scenario())
    assert out["mavlink20"]
    assert out["heartbeat"] == {
        "type": m.MAV_TYPE_HELICOPTER, "autopilot": m.MAV_AUTOPILOT_GENERIC, "sysid": 1, "v2": True,
    }  # fmt: skip
    assert out["ack"] == [m.MAV_CMD_REQUEST_MESSAGE, m.MAV_RESULT_ACCEPTED]
    caps = out["capabilities"]
    assert caps & m.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert caps & m.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert caps & m.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
