"""Long lockstep soak: hours of mission time, the whole station and fleet, every link faulty.

Flies one long mission in lockstep (:func:`gcs.launcher.fly_lockstep`: the
ground station and four Pumas as MAVLink nodes, every message encoded and
decoded) over links that lose, duplicate and reorder datagrams both ways
(``--loss``, ``--duplicate``, ``--reorder``, latency and jitter in simulated
milliseconds). The mission is built to last: a wide area (``--area-km``
square) that takes the swarm hours to cover, three targets to detect and
pinpoint along the way, a fixed and a moving obstacle, and a time limit of
``--hours``.

Every ``--sample-s`` of mission time it records the process's memory (RSS
from ``/proc/self/statm``; the Python heap with ``tracemalloc``, unless
``--no-tracemalloc``) and checks that no mission transfer is stuck: an
operation of a station's mission client still open at the next sample (one
lasts seconds), or a vehicle's upload open at two samples with nothing
committed or failed between. At the end it prints the samples, the link's
counts, the memory slope (least squares over the samples after the first
quarter's, MB per mission hour; "flat" below ``--flat-mb-per-h``) and, with
tracemalloc, the ten source lines whose allocations grew most since the
first quarter. An exception ends the run with it; the exit status is 1 if a
transfer was stuck, a node dropped frames it could not encode or decode, or
memory was not flat.

Run: ``nice -n 10 python bench/soak.py [--hours 4] [--seed 1]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import tracemalloc
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from gcs.launcher import LockstepParts, fly_lockstep
from protocol.links.impairment import LinkProfile
from protocol.mission_file import load_mission

MISSION = """\
name: soak
origin: {{lat: 55.8721, lon: -4.2882}}
altitude_m: 1228.65
area: {{north_m: [0, {side_m}], east_m: [0, {side_m}]}}
swarm:
  size: 4
  entry: {{north_m: -300, east_m: -300}}
  spacing_m: 400
search:
  strategy: paper
  bits_per_axis: 4
  taboo_radius_m: 200
  acceptance_radius_m: 200
  pinpointers: 3
  time_limit_s: {limit_s}
  seed: {seed}
world:
  targets:
    - {{north_m: {t1n}, east_m: {t1e}, radius_m: 250}}
    - {{north_m: {t2n}, east_m: {t2e}, radius_m: 250}}
    - {{north_m: {t3n}, east_m: {t3e}, radius_m: 250}}
  obstacles:
    - {{north_m: {o1}, east_m: {o1}, radius_m: 30}}
    - {{north_m: {o2n}, east_m: {o2e}, radius_m: 20, velocity_mps: {{north: 0, east: -3}}}}
"""


@dataclass
class Sample:
    mission_s: float
    wall_s: float
    rss_mb: float
    heap_mb: float | None
    datagrams: int
    lost: int


@dataclass
class Watch:
    """Samples memory and open transfers between steps of the run."""

    sample_s: float
    trace: bool
    start_wall_s: float = field(default_factory=time.monotonic)
    samples: list[Sample] = field(default_factory=list)
    stuck: list[str] = field(default_factory=list)
    next_s: float = 0.0
    #: Each station client's open operation at the last sample.
    open_ops: dict[int, int] = field(default_factory=dict)
    #: Each vehicle: (commits + failed uploads) at the last sample, if uploading then.
    open_uploads: dict[int, int] = field(default_factory=dict)
    baseline: Any = None
    baseline_index: int | None = None
    quarter_s: float = 0.0
    parts: LockstepParts | None = None

    def __call__(self, parts: LockstepParts) -> None:
        self.parts = parts
        now_s = parts.host.time_s
        if now_s < self.next_s:
            return
        self.next_s = now_s + self.sample_s
        self._check_transfers(parts, now_s)
        heap_mb = tracemalloc.get_traced_memory()[0] / 1e6 if self.trace else None
        counters = parts.network.counters
        sample = Sample(
            now_s, time.monotonic() - self.start_wall_s, rss_mb(), heap_mb,
            counters.sent, counters.lost,
        )  # fmt: skip
        self.samples.append(sample)
        if self.baseline_index is None and now_s >= self.quarter_s:
            # The slope starts after this sample: the snapshot itself takes ~30 MB of RSS.
            self.baseline_index = len(self.samples)
            if self.trace:
                self.baseline = tracemalloc.take_snapshot()

    def _check_transfers(self, parts: LockstepParts, now_s: float) -> None:
        ops = {}
        for sid, client in parts.station.clients.items():
            token = client.active_token
            if token is not None:
                if self.open_ops.get(sid) == token:
                    self.stuck.append(f"t={now_s:.0f}s: station's upload {token} to {sid} open")
                ops[sid] = token
        self.open_ops = ops
        uploads = {}
        for vehicle in parts.host.vehicles:
            server = vehicle.mission
            if server.uploading:
                ended = server.stats["commits"] + server.stats["uploads_failed"]
                if self.open_uploads.get(vehicle.system_id) == ended:
                    self.stuck.append(f"t={now_s:.0f}s: vehicle {vehicle.system_id} upload open")
                uploads[vehicle.system_id] = ended
        self.open_uploads = uploads


def rss_mb() -> float:
    """Resident set size of this process, MB."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


def slope_mb_per_h(samples: list[Sample], attr: str) -> float:
    """Least-squares slope of a memory figure over mission hours."""
    hours = np.array([s.mission_s / 3600.0 for s in samples])
    values = np.array([getattr(s, attr) for s in samples])
    if len(samples) < 3 or np.ptp(hours) == 0:
        return 0.0
    return float(np.polyfit(hours, values, 1)[0])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hours", type=float, default=4.0, help="mission hours (4)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--area-km", type=float, default=30.0, help="side of the area (30)")
    parser.add_argument("--loss", type=float, default=0.1, help="each way (0.1)")
    parser.add_argument("--duplicate", type=float, default=0.05, help="(0.05)")
    parser.add_argument("--reorder", type=float, default=0.1, help="(0.1, held up to 50 ms)")
    parser.add_argument("--latency-ms", type=float, default=20.0, help="simulated ms (20)")
    parser.add_argument("--jitter-ms", type=float, default=20.0, help="simulated ms (20)")
    parser.add_argument("--sample-s", type=float, default=300.0, help="mission s (300)")
    parser.add_argument("--flat-mb-per-h", type=float, default=2.0, help="(2)")
    parser.add_argument("--no-tracemalloc", action="store_true")
    args = parser.parse_args()

    side_m = args.area_km * 1000.0
    text = MISSION.format(
        side_m=side_m, limit_s=args.hours * 3600.0, seed=args.seed,
        t1n=0.3 * side_m, t1e=0.6 * side_m, t2n=0.7 * side_m, t2e=0.2 * side_m,
        t3n=0.8 * side_m, t3e=0.85 * side_m, o1=0.1 * side_m, o2n=0.5 * side_m, o2e=0.5 * side_m,
    )  # fmt: skip
    link = LinkProfile(
        loss=args.loss, duplicate=args.duplicate, reorder=args.reorder,
        latency_s=args.latency_ms / 1000.0, jitter_s=args.jitter_ms / 1000.0,
    )  # fmt: skip
    trace = not args.no_tracemalloc
    if trace:
        tracemalloc.start(1)
    kinds: Counter[str] = Counter()
    watch = Watch(args.sample_s, trace, quarter_s=0.25 * args.hours * 3600.0)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "soak.yaml"
        path.write_text(text)
        mission = load_mission(path)
        flight = fly_lockstep(
            mission, link=link, on_event=lambda _t, e: kinds.update([type(e).__name__]),
            on_step=watch,
        )  # fmt: skip
    station = flight.station
    end_snapshot = tracemalloc.take_snapshot() if trace else None

    cores = os.cpu_count()
    print(
        f"soak: {args.hours:g} h mission, seed {args.seed}, {args.area_km:g} km square, "
        f"link loss {args.loss:g} duplicate {args.duplicate:g} reorder {args.reorder:g} "
        f"latency {args.latency_ms:g} ms jitter {args.jitter_ms:g} ms; {cores} cores"
    )
    print(
        f"ended: {station.end_reason} at t={station.sim_time_s:.0f} s after "
        f"{flight.wall_time_s:.0f} s wall ({station.sim_time_s / flight.wall_time_s:.0f}x)"
    )
    print("mission_h  wall_s  rss_mb  heap_mb  datagrams  lost")
    for s in watch.samples:
        heap = f"{s.heap_mb:7.1f}" if s.heap_mb is not None else "      -"
        print(f"{s.mission_s / 3600:9.2f} {s.wall_s:7.0f} {s.rss_mb:7.1f} {heap} "
              f"{s.datagrams:10d} {s.lost:5d}")  # fmt: skip
    assert watch.parts is not None
    net = watch.parts.network.counters
    print(f"link: {net.sent} datagrams, {net.lost} lost, {net.duplicated} duplicated, "
          f"{net.reordered} reordered; events: "
          + ", ".join(f"{k} {n}" for k, n in kinds.most_common(8)))  # fmt: skip
    report = station.report(flight.wall_time_s)
    print(f"targets pinpointed: {sum(t['pinpointed_s'] is not None for t in report['targets'])}"
          f"/{len(report['targets'])} found; coverage {100 * report['coverage_fraction']:.1f}%; "
          f"upload failures {sum(report['upload_failures'].values())}, "
          f"resends {sum(report['upload_resends'].values())}")  # fmt: skip

    later = watch.samples[watch.baseline_index or 0 :]
    rss_slope = slope_mb_per_h(later, "rss_mb")
    flat = abs(rss_slope) < args.flat_mb_per_h
    line = f"memory after the first quarter: RSS {rss_slope:+.2f} MB/h"
    if trace:
        line += f", Python heap {slope_mb_per_h(later, 'heap_mb'):+.2f} MB/h"
    print(f"{line}: {'flat' if flat else 'NOT FLAT'} (flat: under {args.flat_mb_per_h:g} MB/h)")
    if trace and watch.baseline is not None and end_snapshot is not None:
        print("largest growth since the first quarter (tracemalloc, by line):")
        for stat in end_snapshot.compare_to(watch.baseline, "lineno")[:10]:
            print(
                f"  {stat.size_diff / 1e3:+9.1f} kB {stat.count_diff:+8d} blocks  "
                f"{stat.traceback[0].filename.split('/puma')[-1]}:{stat.traceback[0].lineno}"
            )
    bad = [
        f"{type(node).__name__} {node.system_id}: {node.counters.unencodable} unencodable, "
        f"{node.counters.bad} bad"
        for node in [station, *watch.parts.host.vehicles]
        if node.counters.unencodable or node.counters.bad
    ]
    for problem in watch.stuck + bad:
        print(f"PROBLEM: {problem}")
    print(f"transfers: {'every one ended' if not watch.stuck else 'STUCK'}; no exception")
    return 0 if flat and not watch.stuck and not bad else 1


if __name__ == "__main__":
    sys.exit(main())
