"""Campaign throughput: runs of the paper mission per minute, local pool vs one worker.

Runs ``gcs campaign`` on ``missions/paper.yaml`` (strategy paper, seeds 1..N)
twice into temporary folders: once with one worker (inline, no pool) and once
with the local process pool (``--workers``, default one per core), and prints
wall time, runs per minute, the scaling ratio and the wall time 200 runs
would take at that rate. The full 200 is ``--runs 200``; a smaller N is an
extrapolation (each run is independent, so the rate is steady once the
workers are warm; the pool's start-up, about one run's time, is included).

Run: ``python bench/bench_campaign.py [--runs 200] [--one-runs N] [--workers W]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from gcs.campaign import CampaignSpec, prepare, run_campaign
from protocol.mission_file import load_mission

ROOT = Path(__file__).resolve().parents[1]


def timed_campaign(mission_file: Path, runs: int, workers: int) -> float:
    mission = load_mission(str(mission_file))
    spec = CampaignSpec(mission.name, ("paper",), tuple(range(1, runs + 1)))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "c"
        prepare(out, mission_file, mission, spec)
        start = time.perf_counter()
        outcome = run_campaign(mission, spec, out, workers=workers, progress=None)
        wall = time.perf_counter() - start
    assert outcome.ran == runs
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--mission", default=str(ROOT / "missions" / "paper.yaml"))
    parser.add_argument("--runs", type=int, default=200, help="runs with the pool")
    parser.add_argument("--one-runs", type=int, help="runs with one worker (default --runs)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    mission_file = Path(args.mission)
    one_runs = args.one_runs or args.runs
    timed_campaign(mission_file, 1, 1)  # warm-up: numba cache
    results = []
    for label, runs, workers in (
        ("one worker", one_runs, 1),
        (f"pool of {args.workers}", args.runs, args.workers),
    ):
        wall = timed_campaign(mission_file, runs, workers)
        rate = 60.0 * runs / wall
        results.append(rate)
        print(
            f"{label:12s}: {runs:4d} runs in {wall:7.1f} s = {rate:5.1f} runs/min; "
            f"200 runs ~{200 / rate:5.1f} min"
        )
    print(f"scaling ratio (pool / one worker): {results[1] / results[0]:.2f}")


if __name__ == "__main__":
    main()
