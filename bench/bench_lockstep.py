"""Lockstep mission speed: the whole system's real-time factor next to the vehicles' alone.

Flies the paper mission (``missions/paper.yaml``: 4 Pumas, one target, one
obstacle) in lockstep with the full ground station and the fleet as MAVLink
nodes, every message encoded and decoded (:func:`gcs.launcher.fly_lockstep`,
what ``gcs campaign`` runs; no files written), then, in the same process and
for the same simulated time:

- the fleet's MAVLink side without a GCS or network (``FleetHost``: the
  dynamics plus each vehicle's per-step telemetry snapshot, its services'
  timers and its streams at the rates the GCS asks for, ``LEAN_STREAMS_HZ``,
  every message encoded and dropped);
- the vehicles alone, headless (``Fleet.step``, the same swarm given the
  waypoints the GCS sent them in the whole-system run, in order);
- the whole system again with the station logging every datagram (``flight.tlog``, to
  memory here: what ``gcs run --lockstep`` and a campaign's run folders add);
- the whole system again writing ``events.jsonl`` to a temporary file, each line
  flushed as it is written (what ``gcs run --lockstep`` adds, so that a kill loses at
  most one line);
- the whole system again with MAVLink 2 signing on every node (``--signing-key-file``:
  every frame signed and verified, SHA-256 each way);
- the MAVLink codec alone: every datagram the whole-system run put on the
  link (recorded by a tap on the network during an extra run), decoded by a
  ``Codec`` and each of its messages encoded again. With the vehicles' physics
  this is the part of a run no Python shell around them can remove.

Real-time factor = simulated seconds / wall seconds, and also per CPU second of
this process (``time.process_time``), which a busy shared machine disturbs
less. Best of ``--repeat`` runs.

Run: ``python bench/bench_lockstep.py [--seed 1] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import io
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from gcs.launcher import fly_lockstep
from gcs.run_log import EventLog
from gcs.station import LEAN_STREAMS_HZ
from gcs.tlog import TlogWriter, lockstep_stamp
from protocol.codec import Codec
from protocol.links.lockstep import LockstepNetwork
from protocol.mission_file import Mission, load_mission
from protocol.signing import key_from_text
from simfleet.fleet_host import FleetHost
from simfleet.guidance import Waypoint
from simfleet.scenario import area_centre, make_fleet, start_pose
from simfleet.sim import Fleet

ROOT = Path(__file__).resolve().parents[1]


def _timed(fn):  # type: ignore[no-untyped-def]
    wall, cpu = time.perf_counter(), time.process_time()
    result = fn()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def _datagrams_of(mission: Mission, seed: int) -> list[bytes]:
    """Every datagram one whole-system run transmits, in order (a tap on the network)."""
    carried: list[bytes] = []
    transmit = LockstepNetwork._transmit

    def tap(self: LockstepNetwork, src: object, dst: object, data: bytes) -> None:
        carried.append(data)
        transmit(self, src, dst, data)  # type: ignore[arg-type]

    LockstepNetwork._transmit = tap  # type: ignore[method-assign]
    try:
        fly_lockstep(mission, seed=seed)
    finally:
        LockstepNetwork._transmit = transmit  # type: ignore[method-assign]
    return carried


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--mission", default=str(ROOT / "missions" / "paper.yaml"))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    mission = load_mission(args.mission)
    datagrams = _datagrams_of(mission, args.seed)  # also the warm-up: numba cache, imports

    best: dict[str, tuple[float, float]] = {}
    key = key_from_text("bench")

    def keep(name: str, sim_s: float, wall_s: float, cpu_s: float) -> None:
        w, c = best.get(name, (0.0, 0.0))
        best[name] = (max(w, sim_s / wall_s), max(c, sim_s / cpu_s))

    for _ in range(args.repeat):
        flight, wall, cpu = _timed(lambda: fly_lockstep(mission, seed=args.seed))
        station = flight.station
        sim_s = station.sim_time_s
        keep("whole system (GCS + fleet, MAVLink, lockstep)", sim_s, wall, cpu)

        def with_tlog() -> None:
            with TlogWriter(io.BytesIO(), lockstep_stamp) as tlog:
                fly_lockstep(mission, seed=args.seed, packet_log=tlog)

        _, wall, cpu = _timed(with_tlog)
        keep("whole system writing flight.tlog", sim_s, wall, cpu)

        def with_events() -> None:
            with (
                tempfile.TemporaryDirectory() as folder,
                EventLog(Path(folder) / "events.jsonl") as log,
            ):
                fly_lockstep(mission, seed=args.seed, on_event=log.write)

        _, wall, cpu = _timed(with_events)
        keep("whole system writing events.jsonl", sim_s, wall, cpu)

        signed, wall, cpu = _timed(lambda: fly_lockstep(mission, seed=args.seed, signing_key=key))
        keep("whole system, every frame signed and verified", signed.station.sim_time_s, wall, cpu)

        host = FleetHost(mission, seed=args.seed)
        for vehicle in host.vehicles:
            for msg_id, hz in LEAN_STREAMS_HZ.items():
                vehicle.telemetry_streams.set_rate_hz(msg_id, hz, 0.0)

        def fly_host(host: FleetHost = host, sim_s: float = sim_s) -> None:
            dt = host.control_dt_s
            while host.time_s < sim_s:
                t = host.time_s + dt
                for vehicle in host.vehicles:
                    deadline = vehicle.get_timer()
                    while deadline is not None and deadline <= t:
                        vehicle.handle_timer(deadline)
                        deadline = vehicle.get_timer()
                    vehicle.datagrams_to_send(t)
                host.advance_to(t)

        _, wall, cpu = _timed(fly_host)
        keep("fleet MAVLink side, no GCS, no network", host.time_s, wall, cpu)

        ids = list(range(1, mission.swarm.size + 1))
        centre = area_centre(mission)
        fleet = make_fleet(mission, [start_pose(mission, s, centre) for s in ids], seed=args.seed)
        for i, sid in enumerate(ids):
            fleet.set_route(
                i,
                [
                    Waypoint(n, e, acceptance_radius_m=mission.search.acceptance_radius_m)
                    for n, e in station.waypoints_sent_ne(sid)
                ],
            )

        def fly(fleet: Fleet = fleet, sim_s: float = sim_s) -> None:
            while fleet.time_s < sim_s:
                fleet.step()

        _, wall, cpu = _timed(fly)
        keep("vehicles alone, headless (Fleet.step)", fleet.time_s, wall, cpu)

        def codec_only(datagrams: list[bytes] = datagrams) -> None:
            receiver, sender = Codec(255, 190), Codec(1, 1)
            for data in datagrams:
                for msg in receiver.decode_datagram(data):
                    sender.encode(msg)

        _, wall, cpu = _timed(codec_only)
        keep(f"MAVLink codec alone ({len(datagrams)} datagrams)", sim_s, wall, cpu)

    print(f"{mission.name}, seed {args.seed}: {sim_s:.0f} s simulated, best of {args.repeat}")
    print(f"{'what':48s} {'x real time (wall)':>19s} {'per CPU s':>10s}")
    for name, (w, c) in best.items():
        print(f"{name:48s} {w:18.0f}x {c:9.0f}x")


if __name__ == "__main__":
    main()
