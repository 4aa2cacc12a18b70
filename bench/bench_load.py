"""`gcs serve` against `simfleet up --n N` at speedup K (1): does the station keep up?

The fleet runs as a `simfleet up` process (every stream at its default rate: the
station asks for no lean streams over UDP) sending to the station, which runs in
this process through ``gcs.serve.serve``, the code behind `gcs serve`; the mission
is `missions/paper.yaml` with ``swarm.size: N``, so the station tasks every vehicle.
The station's event log is wrapped to note the wall time (``time.time``) at which
each PRIMARY_SENSOR reading is logged, which is when the station hands it to the
search: that is "handled". Nothing else of the station is touched.

Lag of a reading = handling wall time - the reading's ``time_boot_ms``, less the
smallest such difference of any reading of the run. All vehicles of one `simfleet up`
share its clock, and the fleet stamps each message with its scheduled time, so the
lag counts everything between the vehicle's schedule and the search: the fleet
running late, the loopback, the station's queue and its process period (50 ms). It
can only under-state the true lag by the smallest true lag of the run (that of the
luckiest reading, a few milliseconds). A reading lost on the way (a full socket
buffer) is not lagged but missing: the readings per vehicle per second say it
(5 Hz is all of them).

The station's own share: its ``flight.tlog`` stamps every datagram with the wall time
it was received, so "station lag" = handled - received for the same reading (system
id and ``time_boot_ms``): the queue and the process period alone. "Fleet pace" is the
span of the readings' ``time_boot_ms`` over the wall span: below 1.0 the fleet could
not keep real time (it slows its clock rather than send late), and the end-to-end
lag grows by that however fast the station is.

Warm-up: the window starts ``--warmup-s`` (15 s) after the fleet prints its endpoints.
At 200 vehicles its clock sends the first readings at once and then stands still for
about 8 s, at the start-up of two hundred vehicles and their first plans (the fleet
slows its clock rather than send late); measured from those first readings every later one "lags" by
the stall, though each is handled about 0.1 s after its schedule from then on. The
start-up is the fleet's, not a backlog; ``--warmup-s 0`` shows it.

Backlog: the slope of a straight line fitted to lag against wall time over the run
(a station falling behind makes it positive; ms per minute). Station CPU: this
process's CPU time over the wall time (user + system; 1.0 = a whole core); the
fleet's likewise from /proc.

A busy machine makes all of this noisy (the fleet and the station share its cores with
whatever else runs). Less so: the station's CPU cost per datagram. After the run the
station's own ``flight.tlog`` (every datagram it received, with its time) is fed again,
as fast as it goes, to a fresh station in this process (timers served at the logged
times, what it sends dropped): CPU microseconds per datagram received, and the
capacity that gives against the rate the fleet sends when it keeps real time
(datagrams per simulated second of the run; ``x``, 1.0 = one core just keeps up).
``--replay DIR`` does only that, on a run folder kept from before; with ``PYTHONPATH``
set to an older tree it measures that tree's station on the same datagrams.

At ``--speedup K`` the fleet runs K times the wall clock (as in the tests, which fly
the paper's four vehicles at 20 to 30x): a reading's schedule in wall time is its
``time_boot_ms`` / K, readings are counted per simulated second, and the fleet pace is
simulated over wall time over K.

Run: ``python bench/bench_load.py [--n 200] [--seconds 120] [--baseline-n 50]``;
``--profile FILE`` writes the station's cProfile; ``--keep DIR`` keeps the run folders.
Exit status 1 when a target is missed: p99 lag <= 1 s, slope within +-1 % (0.6 s per
minute), >= 4.9 readings per vehicle per second.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import cProfile
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.append(str(ROOT))  # (appended: PYTHONPATH may name another tree's packages)

import gcs.serve  # noqa: E402
from gcs.fleet_view import SensorReading  # noqa: E402
from gcs.run_log import EventLog  # noqa: E402
from gcs.station import GroundStation  # noqa: E402
from gcs.tlog import read_tlog  # noqa: E402
from protocol.codec import Codec  # noqa: E402
from protocol.dialect_module import mavlink  # noqa: E402
from protocol.mission_file import load_plan  # noqa: E402
from tests.fleet_process import FleetProcess, write_mission  # noqa: E402

MISSION = ROOT / "missions" / "paper.yaml"
_PRIMARY_SENSOR_ID = mavlink.MAVLINK_MSG_ID_PRIMARY_SENSOR.to_bytes(3, "little")
#: Targets.
P99_LAG_S = 1.0
SLOPE_LIMIT = 0.01
READINGS_HZ = 4.9

#: (system id, handled wall s, reading time_s) of every reading handled.
handled: list[tuple[int, float, float]] = []


class TimedEventLog(EventLog):
    """``events.jsonl`` as the station writes it, noting when each reading is handled."""

    def write(self, t_s: float, event: Any) -> None:
        if type(event) is SensorReading:
            handled.append((event.system_id, time.time(), event.time_s))
        super().write(t_s, event)


def cpu_of(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def serve_against_fleet(
    n: int, seconds: float, folder: Path, warmup_s: float, speedup: float
) -> dict[str, float]:
    text = MISSION.read_text().replace("  size: 4\n", f"  size: {n}\n")
    mission = write_mission(folder, text, f"load-{n}.yaml")
    plan = load_plan(mission)
    listening: asyncio.Future[tuple[str, int]] = asyncio.get_running_loop().create_future()
    stop = asyncio.Event()
    handled.clear()
    task = asyncio.create_task(
        gcs.serve.serve(
            plan,
            ("127.0.0.1", 0),
            folder / f"run-{n}",
            wait_s=60.0,
            status=None,
            on_listening=listening.set_result,
            stop=stop,
        )
    )
    host, port = await listening
    fleet = await asyncio.to_thread(
        FleetProcess.start, mission, n=n, speedup=speedup, outs=[f"{host}:{port}"], timeout_s=120
    )
    with fleet:
        await asyncio.sleep(warmup_s)
        cpu0, wall0, fleet_cpu0 = time.process_time(), time.time(), cpu_of(fleet.proc.pid)
        await asyncio.sleep(seconds)
        cpu1, wall1, fleet_cpu1 = time.process_time(), time.time(), cpu_of(fleet.proc.pid)
        stop.set()
        result = await task
        fleet.stop()
    station = result.station
    rows = np.array([r for r in handled if wall0 <= r[1] <= wall1])
    if not len(rows):
        raise SystemExit(f"{n} vehicles: no reading handled in {seconds:g} s")
    behind = rows[:, 1] - rows[:, 2] / speedup
    lag_s = behind - behind.min()
    slope = float(np.polyfit(rows[:, 1] - wall0, lag_s, 1)[0])
    received = received_at(folder / f"run-{n}" / "flight.tlog")
    station_lag_s = np.array([h - received[(int(sid), round(1000 * t))] for sid, h, t in rows])
    wall = wall1 - wall0
    per_vehicle = np.bincount(rows[:, 0].astype(int), minlength=n + 1)[1:] / (wall * speedup)
    return {
        "n": n,
        "heard": len(station.fleet.vehicles),
        "readings": len(rows),
        "min_hz": float(per_vehicle.min()),
        "mean_hz": float(per_vehicle.mean()),
        "p50_ms": 1000 * float(np.percentile(lag_s, 50)),
        "p99_ms": 1000 * float(np.percentile(lag_s, 99)),
        "max_ms": 1000 * float(lag_s.max()),
        "slope": slope,
        "station_p99_ms": 1000 * float(np.percentile(station_lag_s, 99)),
        "station_max_ms": 1000 * float(station_lag_s.max()),
        "pace": float(np.ptp(rows[:, 2]) / np.ptp(rows[:, 1]) / speedup),
        "cpu": (cpu1 - cpu0) / wall,
        "fleet_cpu": (fleet_cpu1 - fleet_cpu0) / wall,
        "datagrams_per_s": station.counters.datagrams_received / (result.wall_time_s or 1.0),
    }


def received_at(tlog: Path) -> dict[tuple[int, int], float]:
    """(system id, time_boot_ms) of each PRIMARY_SENSOR the station received -> wall time."""
    codec = Codec(255, 190)
    records, _torn = read_tlog(tlog.read_bytes())
    out: dict[tuple[int, int], float] = {}
    for stamp_s, packet in records:
        if packet[0] == 0xFD and packet[5] != 255 and packet[7:10] == _PRIMARY_SENSOR_ID:
            for msg in codec.decode_datagram(packet):
                out.setdefault((msg.get_srcSystem(), msg.time_boot_ms), stamp_s)
    return out


def replay(folder: Path) -> dict[str, float]:
    """CPU cost of the station per datagram it received in the run kept in ``folder``."""
    plan = load_plan(folder / "mission.yaml")
    records, _torn = read_tlog((folder / "flight.tlog").read_bytes())
    received = [(t, p) for t, p in records if p[5 if p[0] == 0xFD else 3] != 255]
    station = GroundStation(plan)
    t0 = received[0][0]
    cpu0 = time.process_time()
    for t, packet in received:
        now_s = t - t0
        deadline = station.get_timer()
        while deadline is not None and deadline <= now_s:
            station.handle_timer(deadline)
            station.datagrams_to_send(deadline)
            deadline = station.get_timer()
        sysid = packet[5 if packet[0] == 0xFD else 3]
        station.receive_datagram(packet, ("127.0.0.1", 14600 + sysid), now_s)
        station.datagrams_to_send(now_s)
    cpu_s = time.process_time() - cpu0
    # The rate at which the fleet sends when it keeps real time: per simulated second.
    boot_ms = [key[1] for key in received_at(folder / "flight.tlog")]
    sim_span_s = (max(boot_ms) - min(boot_ms)) / 1000.0
    us = 1e6 * cpu_s / len(received)
    return {"datagrams": len(received), "us": us, "x": 1e6 / us / (len(received) / sim_span_s)}


def row(s: dict[str, float]) -> str:
    return (
        f"| {s['n']:.0f} | {s['heard']:.0f} | {s['min_hz']:.2f} / {s['mean_hz']:.2f} | "
        f"{s['p50_ms']:.0f} | {s['p99_ms']:.0f} | {s['max_ms']:.0f} | "
        f"{60_000 * s['slope']:+.0f} | {s['station_p99_ms']:.0f} / {s['station_max_ms']:.0f} | "
        f"{s['pace']:.2f} | {s['cpu']:.2f} | {s['fleet_cpu']:.2f} | "
        f"{s['datagrams_per_s']:.0f} |"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=200)
    parser.add_argument("--seconds", type=float, default=120.0)
    parser.add_argument(
        "--warmup-s", type=float, default=15.0, help="seconds before the measured window"
    )
    parser.add_argument("--baseline-n", type=int, default=50, help="0: no baseline run")
    parser.add_argument(
        "--speedup", type=float, default=1.0, help="the fleet's simulated s per wall s"
    )
    parser.add_argument("--profile", metavar="FILE", help="cProfile of the station (last run)")
    parser.add_argument("--keep", metavar="DIR", help="keep the run folders here")
    parser.add_argument("--replay", metavar="DIR", help="only replay this run folder's tlog")
    args = parser.parse_args()
    if args.replay:
        r = replay(Path(args.replay))
        print(f"replay of {args.replay}: {r['datagrams']:.0f} datagrams, {r['us']:.1f} CPU us "
              f"each: {r['x']:.1f}x the fleet's rate at real time")  # fmt: skip
        return 0
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-load-"))
    folder.mkdir(parents=True, exist_ok=True)
    print(
        f"cores: {os.cpu_count()}; speedup {args.speedup:g}; "
        f"load average before: {os.getloadavg()[0]:.1f}"
    )
    print(
        "| vehicles | heard | readings per vehicle per s, min / mean | p50 lag ms | p99 lag ms "
        "| max lag ms | lag slope ms per min | station lag p99 / max ms | fleet pace "
        "| station CPU | fleet CPU | datagrams per s | replay CPU us per datagram "
        "| replay capacity |"
    )
    print("|" + " ---: |" * 14)
    sizes = [args.baseline_n, args.n] if args.baseline_n else [args.n]
    last: dict[str, float] = {}
    for n in sizes:
        profile = cProfile.Profile() if args.profile and n == args.n else None
        with profile or contextlib.nullcontext():
            last = asyncio.run(
                serve_against_fleet(n, args.seconds, folder, args.warmup_s, args.speedup)
            )
        if profile is not None:
            profile.dump_stats(args.profile)
        r = replay(folder / f"run-{n}")
        print(row(last) + f" {r['us']:.1f} | {r['x']:.1f}x |", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    ok = (
        last["p99_ms"] <= 1000 * P99_LAG_S
        and abs(last["slope"]) <= SLOPE_LIMIT
        and last["min_hz"] >= READINGS_HZ
    )
    print(
        f"targets: p99 lag <= {P99_LAG_S:g} s, |slope| <= {60_000 * SLOPE_LIMIT:.0f} ms per "
        f"min, >= {READINGS_HZ} readings per vehicle per s: {'met' if ok else 'MISSED'}"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    gcs.serve.EventLog = TimedEventLog  # type: ignore[misc]
    raise SystemExit(main())
