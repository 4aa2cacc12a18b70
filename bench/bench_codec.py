"""Encode/decode rate: the project's path (Codec + Node dispatch) against bare pymavlink.

Run from the repository root::

    python bench/bench_codec.py [--n 5000] [--repeat 7]

For each message it measures, in the same process and run, messages per
second of:

- bare encode: ``msg.pack(mav)`` on the generated ``MAVLink`` object;
- bare decode: ``mav.parse_buffer(frame)`` (robust parsing, one frame per call);
- project encode: a service queues the message, ``Node.datagrams_to_send()``
  routes and encodes it (sequence advancing) into a datagram;
- project decode: ``Node.receive_datagram(frame, addr, now_s)`` decodes,
  records the peer, applies the target filter and dispatches the message to a
  vehicle's services (heartbeat emitter, link watchdog, command server, param
  server, stream scheduler) and a counting sink.

The best of ``--repeat`` runs is kept for each cell. The ratio is project /
bare; the target is >= 0.7.
"""

from __future__ import annotations

import argparse
import math
import platform
import time
from collections.abc import Callable

from protocol.codec import Codec
from protocol.commands import CommandServer
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.heartbeat import HeartbeatEmitter, LinkWatchdog
from protocol.node import Node
from protocol.params import ParamServer, ParamStore
from protocol.service import Microservice
from protocol.streams import StreamScheduler

m = mavlink
TARGET_RATIO = 0.7


class Sink(Microservice):
    def __init__(self) -> None:
        super().__init__()
        self.count = 0

    def handle_message(self, msg: MAVLinkMessage, now_s: float) -> None:
        self.count += 1


class Source(Microservice):
    def push(self, msg: MAVLinkMessage) -> None:
        self._send(msg)


def messages() -> list[MAVLinkMessage]:
    return [
        m.MAVLink_heartbeat_message(m.MAV_TYPE_HELICOPTER, m.MAV_AUTOPILOT_GENERIC, 0, 0, 3, 3),
        m.MAVLink_global_position_int_message(
            123456, 558721000, -42882000, 1228650, 1228650, 4208, -12, 0, 9000
        ),
        m.MAVLink_mission_item_int_message(
            1,
            1,
            7,
            m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            m.MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0.0,
            200.0,
            0.0,
            math.nan,
            558721000,
            -42882000,
            1228.65,
            0,
        ),
        m.MAVLink_primary_sensor_message(123456, 558721000, -42882000, 1520.5, 980.25, 0.31, 250.0),
        m.MAVLink_proximity_state_message(123456, 1, 0, 120.0, math.nan, 300.0, -90.0),
    ]


def vehicle_node(sink: Sink, source: Source) -> Node:
    store = ParamStore()
    store.add("ACCEPT_RADIUS_M", 200.0)
    streams = StreamScheduler({m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0})
    services: list[Microservice] = [
        HeartbeatEmitter(),
        LinkWatchdog(),
        CommandServer(streams=streams),
        ParamServer(store),
        streams,
        sink,
        source,
    ]
    return Node(1, 1, services)


def rates(fns: list[Callable[[int], None]], n: int, repeat: int) -> list[float]:
    """Best rate (calls/s) of each ``fn(n)``, the runs interleaved so that noise from
    other processes on the machine hits every contender alike."""
    best = [math.inf] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn(n)
            best[i] = min(best[i], time.perf_counter() - t0)
    return [n / b for b in best]


def bench(n: int, repeat: int) -> list[tuple[str, float, float, float, float]]:
    rows = []
    for msg in messages():
        mav = m.MAVLink(None, 1, 1)
        mav.robust_parsing = True
        gcs = Codec(255, 190)
        frame = gcs.encode(msg)
        # The node drops a frame that repeats the previous one (a link duplicate): feed
        # it a round of distinct sequence numbers, as a real sender does.
        frames = [frame, *(gcs.encode(msg) for _ in range(255))]

        def bare_encode(k: int, msg: MAVLinkMessage = msg, mav: m.MAVLink = mav) -> None:
            for _ in range(k):
                msg.pack(mav)

        def bare_decode(k: int, frame: bytes = frame, mav: m.MAVLink = mav) -> None:
            parse = mav.parse_buffer
            for _ in range(k):
                parse(frame)

        sink, source = Sink(), Source()
        node = vehicle_node(sink, source)
        addr = ("127.0.0.1", 14550)

        def project_encode(
            k: int, msg: MAVLinkMessage = msg, node: Node = node, source: Source = source
        ) -> None:
            push, drain = source.push, node.datagrams_to_send
            for _ in range(k):
                push(msg)
                drain()

        def project_decode(
            k: int, frames: list[bytes] = frames, node: Node = node, addr: tuple[str, int] = addr
        ) -> None:
            receive = node.receive_datagram
            for i in range(k):
                receive(frames[i & 255], addr, i * 1e-3)

        contenders = [bare_encode, project_encode, bare_decode, project_decode]
        be, pe, bd, pd = rates(contenders, n, repeat)
        assert sink.count == n * repeat, "every decoded message reached the services"
        rows.append((msg.get_type(), be, pe, bd, pd))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=5000, help="messages per timed run")
    parser.add_argument("--repeat", type=int, default=7, help="timed runs per cell (best kept)")
    args = parser.parse_args(argv)
    rows = bench(args.n, args.repeat)
    print(f"python {platform.python_version()}, n={args.n}, best of {args.repeat}; msgs/s")
    print()
    print("| message | bare pack | project encode | ratio | bare parse_buffer "
          "| project decode | ratio |")  # fmt: skip
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    worst = math.inf
    for name, be, pe, bd, pd in rows:
        worst = min(worst, pe / be, pd / bd)
        print(
            f"| {name} | {be:,.0f} | {pe:,.0f} | {pe / be:.2f} | {bd:,.0f} | {pd:,.0f} "
            f"| {pd / bd:.2f} |"
        )
    print()
    verdict = "meets" if worst >= TARGET_RATIO else "MISSES"
    print(f"worst ratio {worst:.2f}: {verdict} the target of {TARGET_RATIO}")
    return 0 if worst >= TARGET_RATIO else 1


if __name__ == "__main__":
    raise SystemExit(main())
