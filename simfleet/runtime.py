"""``simfleet up``: the fleet on real UDP, in simulated time ``speedup`` x the wall clock.

Vehicle ``i`` gets its own UDP endpoint on ``base_port + i``; it answers
every peer it hears from and also sends to each ``--out``. The endpoints
form one ``EndpointGroup``: they only receive, and one task does the rest,
stepping the simulation whenever simulated time has moved a control period
on and serving every vehicle's timers (telemetry, heartbeats, mission
retries) at their deadlines. A task per vehicle cost more than the
simulation itself at 200 vehicles; and at a high speedup, when the loop
wakes late, each deadline missed is still served at its own simulated time,
so streams keep their rate in simulated time (catch-up bounded, see
``EndpointGroup``).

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
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from protocol.links.impairment import PERFECT, Impairment, LinkProfile
from protocol.links.udp import EndpointGroup
from protocol.node import Address, signing_text
from protocol.signing import SigningKey, SigningSession
from protocol.signing_setup import SigningSetupServer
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
    signing_key: SigningKey | None = None
    """Every vehicle signs with it and obeys only what is signed with it."""
    accept_signing_setup: bool = False
    """An unkeyed vehicle takes its first key from an unsigned SETUP_SIGNING."""
    link: LinkProfile = PERFECT
    """What every vehicle's link does to the datagrams it sends and receives (wall seconds)."""
    link_seed: int = 0


async def serve_fleet(host: FleetHost, options: UpOptions, stop: asyncio.Event) -> None:
    """Run the fleet on UDP until ``stop`` is set; writes truth.json when asked."""
    clock = SimClock(host, options.speedup, time.monotonic)
    impairment = Impairment(options.link_seed, options.link) if options.link.impaired else None
    group = EndpointGroup(clock=clock, time_scale=options.speedup, impairment=impairment)
    try:
        for vehicle in host.vehicles:
            if options.signing_key is not None:
                vehicle.use_signing(SigningSession(options.signing_key), time.time)
            vehicle.add_service(
                SigningSetupServer(vehicle, time.time, accept_unkeyed=options.accept_signing_setup)
            )
        for vehicle in host.vehicles:
            # Peers heartbeat at 1 Hz of *their* clock, the wall clock: a peer stays
            # known for 10 wall seconds of silence, whatever the speedup.
            vehicle.peer_timeout_s = PEER_TIMEOUT_WALL_S * options.speedup
            # Likewise the mission server's re-request timeout is a network round trip
            # (250 ms of simulated time at speedup 25 would be 10 ms on the wire), and
            # its upload timeout the patience of a station, in wall seconds.
            vehicle.mission.item_timeout_s *= options.speedup
            vehicle.mission.upload_timeout_s *= options.speedup
            # And FS_GCS_TIMEOUT_S counts seconds of the station's clock (its heartbeats).
            vehicle.failsafe.time_scale = options.speedup
            await group.open(
                vehicle,
                options.bind_host,
                options.base_port + vehicle.system_id,
                outputs=options.outputs,
            )
        if not options.quiet:
            for ep in group.endpoints:
                host_, port = ep.local_address
                print(f"vehicle {ep.node.system_id}: udp {host_}:{port}", flush=True)
            outs = ", ".join(f"{h}:{p}" for h, p in options.outputs) or "none"
            signed = "; signing" if options.signing_key is not None else ""
            print(
                f"sending to {outs}; speedup {options.speedup:g}{signed}"
                f"{_link_text(options.link)}; Ctrl-C stops",
                flush=True,
            )
        await _run(host, clock, group, options, stop)
    finally:
        await group.close()
        if options.truth_out is not None:
            options.truth_out.parent.mkdir(parents=True, exist_ok=True)
            options.truth_out.write_text(json.dumps(host.truth(), indent=1))


async def _run(
    host: FleetHost,
    clock: SimClock,
    group: EndpointGroup,
    options: UpOptions,
    stop: asyncio.Event,
) -> None:
    """The one loop: steps the simulation and serves every vehicle's timers.

    Telemetry between two steps is built from the earlier step's state (position
    extrapolated), so the deadlines before a step's end are served before it is
    taken; each deadline at its own simulated time, however late the loop woke.
    """
    dt = host.control_dt_s
    speedup = options.speedup
    backlog_s = max(_MAX_BACKLOG_STEPS * dt, _MAX_BACKLOG_WALL_S * speedup)
    waker = _Waker(stop, group)
    waker.install()
    wall_start, sim_start = time.monotonic(), host.time_s
    next_status = wall_start + options.status_period_s
    behind = False
    try:
        while not stop.is_set():
            target = clock.free_running_s()
            # Far behind: the machine cannot keep up. Slow time down (rebase) rather
            # than burst through the backlog; a shorter stall (another process had
            # the core) is caught up, or a high speedup would slow at every hiccup.
            if target - host.time_s > backlog_s:
                behind = True
                clock.rebase()
                target = clock.free_running_s()
            while host.time_s + dt <= target + _EPSILON_S:
                group.serve(host.time_s + dt - _EPSILON_S, before=True)
                host.step()
                group.flush()  # what the step queued (alerts, items reached)
            until_s = min(clock(), host.time_s + dt - _EPSILON_S)
            deadline = group.serve(until_s, before=True)
            now = time.monotonic()
            if not options.quiet and now >= next_status:
                next_status = now + options.status_period_s
                achieved = (host.time_s - sim_start) / max(now - wall_start, 1e-9)
                print(_status(host, group, speedup, achieved, behind), flush=True)
                behind = False
            wake_s = host.time_s + dt
            if deadline is not None and deadline < wake_s:
                wake_s = deadline
            delay = (wake_s - clock.free_running_s()) / speedup
            if deadline is not None and deadline < until_s:
                delay = max(delay, 0.001)  # a service that does not move its deadline
            await group.sleep(min(delay, _MAX_SLEEP_WALL_S), wake_s)
    finally:
        waker.remove()


#: Backlog after which simulated time is slowed down (the clock rebased): the larger
#: of this many control steps and this many wall seconds of simulated time.
_MAX_BACKLOG_STEPS = 5
_MAX_BACKLOG_WALL_S = 0.25
#: The loop wakes at least this often (wall seconds), whatever the deadlines.
_MAX_SLEEP_WALL_S = 0.05
_EPSILON_S = 1e-9


class _Waker:
    """SIGINT and SIGTERM set ``stop`` and wake the loop at once."""

    def __init__(self, stop: asyncio.Event, group: EndpointGroup) -> None:
        self.stop = stop
        self.group = group
        self.loop: asyncio.AbstractEventLoop | None = None

    def __call__(self) -> None:
        self.stop.set()
        self.group.wake()

    def install(self) -> None:
        self.loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
                self.loop.add_signal_handler(sig, self)

    def remove(self) -> None:
        """Back to setting ``stop`` only (a second signal while closing is harmless)."""
        if self.loop is not None:
            for sig in (signal.SIGINT, signal.SIGTERM):
                with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
                    self.loop.add_signal_handler(sig, self.stop.set)


def _link_text(link: LinkProfile) -> str:
    if not link.impaired:
        return ""
    return (
        f"; link loss {link.loss:g} duplicate {link.duplicate:g} "
        f"latency {1000 * link.latency_s:g} ms jitter {1000 * link.jitter_s:g} ms"
    )


def _status(
    host: FleetHost,
    group: EndpointGroup,
    requested: float,
    achieved: float,
    behind: bool,
) -> str:
    endpoints = group.endpoints
    peers = sum(len(ep.node.recent_peers()) for ep in endpoints)
    msgs_in = sum(ep.node.counters.received for ep in endpoints)
    msgs_out = sum(ep.node.counters.sent for ep in endpoints)
    bad = sum(ep.counters.bad_datagrams for ep in endpoints)
    note = "  (cannot keep up: slowed down)" if behind else ""
    impairment = group.impairment
    link = ""
    if impairment is not None:
        c = impairment.counters
        link = f" link lost={c.lost} duplicated={c.duplicated}"
    return (
        f"t={host.time_s:8.1f}s speedup {achieved:6.1f}x of {requested:g}x "
        f"peers={peers} in={msgs_in} out={msgs_out} bad={bad}{link}"
        f"{signing_text([ep.node for ep in endpoints])}{note}"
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
