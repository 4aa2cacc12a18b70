"""``simfleet up``: the fleet on real UDP, in simulated time ``speedup`` x the wall clock.

Vehicle ``i`` gets its own UDP endpoint on ``base_port + i``; it answers
every peer it hears from and also sends to each ``--out``. One task steps
the simulation whenever simulated time has moved a control period on.

Simulated time follows the wall clock times ``speedup``, but never runs
more than one control period ahead of the simulation: when the machine
cannot keep up, time slows down instead of the telemetry lying, and the
status line says so (``achieved`` below ``requested``).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from protocol.links.udp import UdpEndpoint
from protocol.node import Address
from simfleet.fleet_host import FleetHost

#: Seconds of wall time between two status lines.
STATUS_PERIOD_S = 5.0
#: Wall seconds of silence after which a vehicle stops sending to a peer.
PEER_TIMEOUT_WALL_S = 10.0


class SimClock:
    """Simulated seconds: wall time x ``speedup``, held back to the simulation's pace."""

    def __init__(self, host: FleetHost, speedup: float, wall: Callable[[], float]) -> None:
        self.host = host
        self.speedup = speedup
        self.wall = wall
        self._wall0 = wall()
        self._sim0 = host.time_s

    def free_running_s(self) -> float:
        """Where simulated time would be if the simulation always kept up."""
        return self._sim0 + (self.wall() - self._wall0) * self.speedup

    def __call__(self) -> float:
        return min(self.free_running_s(), self.host.time_s + self.host.control_dt_s)

    def rebase(self) -> None:
        """Restart the wall-clock mapping at the simulation's time (after falling behind)."""
        self._wall0 = self.wall()
        self._sim0 = self.host.time_s


@dataclass
class UpOptions:
    """What ``simfleet up`` was asked for."""

    speedup: float
    bind_host: str
    base_port: int
    outputs: tuple[Address, ...]
    truth_out: Path | None
    quiet: bool = False
    status_period_s: float = STATUS_PERIOD_S


async def serve_fleet(host: FleetHost, options: UpOptions, stop: asyncio.Event) -> None:
    """Run the fleet on UDP until ``stop`` is set; writes truth.json when asked."""
    clock = SimClock(host, options.speedup, time.monotonic)
    endpoints: list[UdpEndpoint] = []
    try:
        for vehicle in host.vehicles:
            # Peers heartbeat at 1 Hz of *their* clock, the wall clock: a peer stays
            # known for 10 wall seconds of silence, whatever the speedup.
            vehicle.peer_timeout_s = PEER_TIMEOUT_WALL_S * options.speedup
            endpoints.append(
                await UdpEndpoint.open(
                    vehicle,
                    options.bind_host,
                    options.base_port + vehicle.system_id,
                    outputs=options.outputs,
                    clock=clock,
                    time_scale=options.speedup,
                )
            )
        if not options.quiet:
            for ep in endpoints:
                host_, port = ep.local_address
                print(f"vehicle {ep.node.system_id}: udp {host_}:{port}", flush=True)
            outs = ", ".join(f"{h}:{p}" for h, p in options.outputs) or "none"
            print(f"sending to {outs}; speedup {options.speedup:g}; Ctrl-C stops", flush=True)
        await _step_until(host, clock, endpoints, options, stop)
    finally:
        for ep in endpoints:
            await ep.close()
        if options.truth_out is not None:
            options.truth_out.parent.mkdir(parents=True, exist_ok=True)
            options.truth_out.write_text(json.dumps(host.truth(), indent=1))


async def _step_until(
    host: FleetHost,
    clock: SimClock,
    endpoints: Sequence[UdpEndpoint],
    options: UpOptions,
    stop: asyncio.Event,
) -> None:
    dt = host.control_dt_s
    wall_start, sim_start = time.monotonic(), host.time_s
    next_status = wall_start + options.status_period_s
    behind = False
    while not stop.is_set():
        target = clock.free_running_s()
        if host.advance_to(target):
            for ep in endpoints:
                ep.wake()
        # More than a few steps behind: the machine cannot keep up. Slow time down
        # (rebase) rather than burst through the backlog.
        if target - host.time_s > 5 * dt:
            behind = True
            clock.rebase()
        now = time.monotonic()
        if not options.quiet and now >= next_status:
            next_status = now + options.status_period_s
            achieved = (host.time_s - sim_start) / max(now - wall_start, 1e-9)
            print(_status(host, endpoints, options.speedup, achieved, behind), flush=True)
            behind = False
        delay = (host.time_s + dt - clock.free_running_s()) / options.speedup
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), max(0.0, delay))


def _status(
    host: FleetHost,
    endpoints: Sequence[UdpEndpoint],
    requested: float,
    achieved: float,
    behind: bool,
) -> str:
    peers = sum(len(ep.node.recent_peers()) for ep in endpoints)
    msgs_in = sum(ep.node.counters.received for ep in endpoints)
    msgs_out = sum(ep.node.counters.sent for ep in endpoints)
    bad = sum(ep.counters.bad_datagrams for ep in endpoints)
    note = "  (cannot keep up: slowed down)" if behind else ""
    return (
        f"t={host.time_s:8.1f}s speedup {achieved:6.1f}x of {requested:g}x "
        f"peers={peers} in={msgs_in} out={msgs_out} bad={bad}{note}"
    )


def run_up(host: FleetHost, options: UpOptions) -> int:
    """Serve until SIGINT or SIGTERM; returns the exit status."""

    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await serve_fleet(host, options, stop)

    asyncio.run(main())
    if not options.quiet:
        print(f"stopped at t={host.time_s:.1f}s", file=sys.stderr)
    return 0
