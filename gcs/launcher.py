"""``gcs run``: the composition root that starts the fleet and the GCS together.

The one module of ``gcs`` allowed to import ``simfleet`` and to read the
mission's truth (DESIGN.md): over real UDP it starts ``simfleet up`` as a
child process and runs :func:`gcs.serve.serve` against it; with
``lockstep`` it hosts the fleet in-process on the in-memory link, with no
wall clock, so the run is a pure function of the mission and its seed. Both
end by scoring the GCS's estimates against the simulator's truth.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TextIO

from gcs.run_folder import copy_mission, write_results
from gcs.run_log import EventLog
from gcs.score import COLLISION_SEPARATION_M, TargetScore, score_targets
from gcs.serve import serve
from gcs.station import LEAN_STREAMS_HZ, EventSink, GroundStation, PacketLog
from gcs.tlog import lockstep_stamp, open_tlog
from gcs.web.live import serving
from protocol.links.impairment import PERFECT, LinkProfile
from protocol.links.lockstep import LockstepNetwork
from protocol.links.options import link_arguments
from protocol.links.udp import free_port_block
from protocol.mission_file import Mission, MissionPlan
from protocol.node import Address
from protocol.signing import SIGNING_EPOCH_UNIX_S, SigningKey, SigningSession
from simfleet.fleet_host import FleetHost

#: Wall seconds to wait for the fleet process to stop after SIGTERM.
FLEET_STOP_TIMEOUT_S = 10.0
_GCS_ADDRESS = ("gcs", 14550)


@dataclass
class RunOutcome:
    """What a run produced: the report, the truth and the score."""

    report: dict[str, Any]
    truth: dict[str, Any]
    scores: list[TargetScore]


@dataclass(frozen=True)
class LockstepParts:
    """What a lockstep run is made of, for a watcher between steps (read, never change)."""

    station: GroundStation
    host: FleetHost
    network: LockstepNetwork


@dataclass
class LockstepFlight:
    """A lockstep run before anything is written: the station, the truth and the wall time."""

    station: GroundStation
    truth: dict[str, Any]
    wall_time_s: float


def fly_lockstep(
    mission: Mission,
    *,
    seed: int | None = None,
    on_event: EventSink | None = None,
    status: TextIO | None = None,
    packet_log: PacketLog | None = None,
    view: Address | None = None,
    signing_key: SigningKey | None = None,
    link: LinkProfile = PERFECT,
    link_seed: int | None = None,
    on_step: Callable[[LockstepParts], None] | None = None,
) -> LockstepFlight:
    """Fly the mission in-process in lockstep, deterministic for the seed; write nothing.

    The fleet (:class:`simfleet.fleet_host.FleetHost`) and the ground station
    are MAVLink nodes on one :class:`~protocol.links.lockstep.LockstepNetwork`,
    every message encoded and decoded; ``on_event`` receives what the station
    logs (``events.jsonl`` in a run folder), ``packet_log`` every datagram it
    sends and receives (``flight.tlog``, stamped with :func:`gcs.tlog.lockstep_stamp`).
    ``view`` serves the live view there while the mission flies; it reads the
    station between steps and changes nothing. With ``signing_key`` every node
    signs and verifies, its stamps following the network's clock from the
    signing epoch (no wall clock: the run stays a function of its seed).
    ``link`` impairs every link of the network both ways (simulated seconds),
    its draws seeded by ``link_seed`` (default: the run seed). ``on_step`` is
    called after every control step with the parts (a soak watches them).
    """
    host = FleetHost(mission, seed=seed)
    plan = mission.plan()
    if seed is not None:
        plan = _with_seed(plan, seed)
    network = LockstepNetwork(host.seed if link_seed is None else link_seed, default_profile=link)

    def clock() -> float:
        return SIGNING_EPOCH_UNIX_S + network.now_s

    def session() -> SigningSession | None:
        return None if signing_key is None else SigningSession(signing_key)

    for vehicle in host.vehicles:
        if signing_key is not None:
            vehicle.use_signing(session(), clock)
        network.attach(vehicle, ("vehicle", 14600 + vehicle.system_id), outputs=[_GCS_ADDRESS])
    start = time.monotonic()
    station = GroundStation(
        plan, on_event=on_event, stream_rates_hz=LEAN_STREAMS_HZ, process_period_s=0.2,
        signing=session(), wall_clock=clock,
    )  # fmt: skip
    station.packet_log = packet_log
    network.attach(station, _GCS_ADDRESS)
    dt = host.control_dt_s
    next_status = start
    limit_s = mission.search.time_limit_s + 10 * dt
    parts = LockstepParts(station, host, network)
    with serving(station, view) as live:
        while not station.finished and host.time_s < limit_s:
            t = host.time_s + dt
            network.advance_to(t)
            host.advance_to(t)
            if status is not None and time.monotonic() >= next_status:
                next_status = time.monotonic() + 2.0
                print(station.status_line(), file=status, flush=True)
            if live is not None:
                live.publish()
            if on_step is not None:
                on_step(parts)
    return LockstepFlight(station, host.truth(), time.monotonic() - start)


def run_lockstep(
    mission: Mission,
    out_dir: Path,
    *,
    seed: int | None = None,
    status: TextIO | None = None,
    events: bool = True,
    plot: bool = True,
    view: Address | None = None,
    signing_key: SigningKey | None = None,
    link: LinkProfile = PERFECT,
    link_seed: int | None = None,
) -> RunOutcome:
    """Fly the mission in lockstep and write its run folder (``events.jsonl`` and
    ``paths.png`` unless told not to; ``report.json``, ``truth.json`` and
    ``flight.tlog`` always); ``signing_key``, ``link`` and ``link_seed`` as
    :func:`fly_lockstep`."""
    out_dir.mkdir(parents=True, exist_ok=True)
    copy_mission(out_dir, mission)
    with open_tlog(out_dir, lockstep_stamp) as tlog:
        if events:
            with EventLog(out_dir / "events.jsonl") as log:
                flight = fly_lockstep(
                    mission, seed=seed, on_event=log.write, status=status, packet_log=tlog,
                    view=view, signing_key=signing_key, link=link, link_seed=link_seed,
                )  # fmt: skip
        else:
            flight = fly_lockstep(
                mission, seed=seed, status=status, packet_log=tlog, view=view,
                signing_key=signing_key, link=link, link_seed=link_seed,
            )  # fmt: skip
    return _finish(flight.station, flight.truth, out_dir, flight.wall_time_s, plot=plot)


def run_udp(
    mission: Mission,
    out_dir: Path,
    *,
    speedup: float,
    status: TextIO | None = sys.stderr,
    view: Address | None = None,
    signing_key: SigningKey | None = None,
    fleet_key_file: Path | None = None,
    wait_s: float = 60.0,
    link: LinkProfile = PERFECT,
    link_seed: int | None = None,
) -> RunOutcome:
    """Start ``simfleet up`` as a child process and run the GCS against it over UDP.

    The station signs with ``signing_key``; the fleet is given ``fleet_key_file``
    (the file's name, never the key, goes on its command line), and ``link``
    and ``link_seed`` (its ``--link-*`` options: it impairs every datagram it
    sends and receives). ``wait_s`` as :func:`gcs.serve.serve`.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    truth_path = out_dir / "truth.json"
    truth_path.unlink(missing_ok=True)

    async def main() -> tuple[GroundStation, float]:
        fleet: subprocess.Popen[bytes] | None = None
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)

        def start_fleet(listen: tuple[str, int]) -> None:
            nonlocal fleet
            fleet = subprocess.Popen(
                [
                    sys.executable, "-m", "simfleet", "up",
                    "--mission", str(mission.source),
                    "--base-port", str(free_port_block(mission.swarm.size)),
                    "--out", f"{listen[0]}:{listen[1]}",
                    "--speedup", f"{speedup:g}",
                    "--truth-out", str(truth_path),
                    "--quiet",
                    *(["--signing-key-file", str(fleet_key_file)] if fleet_key_file else []),
                    *link_arguments(link, link_seed),
                ],
                env={**os.environ, "PYTHONUNBUFFERED": "1"},
            )  # fmt: skip

        try:
            result = await serve(
                mission.plan(),
                ("127.0.0.1", 0),
                out_dir,
                status=status,
                on_listening=start_fleet,
                stop=stop,
                fleet_exit_status=lambda: None if fleet is None else fleet.poll(),
                view=view,
                signing_key=signing_key,
                wait_s=wait_s,
            )
        finally:
            if fleet is not None:
                stop_process(fleet)
        return result.station, result.wall_time_s

    station, wall_s = asyncio.run(main())
    truth = json.loads(truth_path.read_text()) if truth_path.exists() else {}
    return _finish(station, truth, out_dir, wall_s)


def stop_process(process: subprocess.Popen[bytes]) -> None:
    """SIGTERM, then SIGKILL if it does not stop in time."""
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(FLEET_STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def _finish(
    station: GroundStation,
    truth: dict[str, Any],
    out_dir: Path,
    wall_s: float,
    *,
    plot: bool = True,
) -> RunOutcome:
    if truth:
        (out_dir / "truth.json").write_text(json.dumps(truth, indent=1) + "\n")
    if plot:
        report = write_results(out_dir, station, wall_s, truth)
    else:
        report = station.report(wall_s)
        (out_dir / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    return RunOutcome(report, truth, score_report(report, truth, station.plan))


def score_report(
    report: dict[str, Any], truth: dict[str, Any], plan: MissionPlan
) -> list[TargetScore]:
    """Match the report's estimates to the true targets (within scan + target radius)."""
    return score_targets(
        [(t["north_m"], t["east_m"]) for t in truth.get("targets", [])],
        [(t["north_m"], t["east_m"], t["pinpointed_s"]) for t in report["targets"]],
        match_radius_m=plan.search.scan_radius_m + plan.search.target_radius_m,
    )


def _with_seed(plan: MissionPlan, seed: int) -> MissionPlan:
    return replace(plan, search=replace(plan.search, seed=seed))


def format_score(outcome: RunOutcome) -> str:
    """The lines ``gcs run`` ends with: each true target, its estimate and the error."""
    report = outcome.report
    lines = [
        f"{report['mission']}: {report['end_reason']} at t={report['sim_time_s']:.0f} s "
        f"(wall {report['wall_time_s']:.1f} s), coverage {100 * report['coverage_fraction']:.1f}%"
    ]
    for i, s in enumerate(outcome.scores, 1):
        where = f"true target {i} at ({s.true_north_m:.0f}, {s.true_east_m:.0f}) m"
        if s.error_m is None:
            lines.append(f"  {where}: not found")
        else:
            when = (
                "not pinpointed"
                if s.pinpointed_s is None
                else f"pinpointed at {s.pinpointed_s:.0f} s"
            )
            lines.append(
                f"  {where}: estimate ({s.estimate_north_m:.1f}, {s.estimate_east_m:.1f}) m, "
                f"error {s.error_m:.1f} m, {when}"
            )
    clearances = outcome.truth.get("min_obstacle_clearance_m", {})
    if clearances:
        worst = min((c for c in clearances.values() if c is not None), default=None)
        if worst is not None:
            verdict = "no collision" if worst >= 0 else "COLLISION"
            lines.append(f"  closest approach to an obstacle's edge: {worst:.1f} m ({verdict})")
    separation = outcome.truth.get("min_vehicle_separation_m")
    if separation is not None:
        a, b = outcome.truth["min_vehicle_separation_pair"]
        verdict = "COLLISION" if separation < COLLISION_SEPARATION_M else "no collision"
        lines.append(
            f"  closest approach of two vehicles: {separation:.1f} m, {a} and {b} at "
            f"t={outcome.truth['min_vehicle_separation_time_s']:.0f} s ({verdict})"
        )
    return "\n".join(lines)
