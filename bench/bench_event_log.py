"""What writing ``events.jsonl`` costs a lockstep run, and the per-line flush's share.

Flies the paper mission (cut at ``--time-limit-s``) in lockstep three ways: with no
log, writing each event's line and flushing it (what :class:`gcs.run_log.EventLog`
does, so that a kill loses at most the line being written), and writing the lines
buffered. Prints the best real-time factor per CPU second of each over ``--repeat``
rounds.

Run: ``python bench/bench_event_log.py [--repeat 5] [--time-limit-s 400]``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from gcs.launcher import fly_lockstep
from gcs.run_log import event_record
from protocol.mission_file import load_mission

ROOT = Path(__file__).resolve().parents[1]
MODES = ("no log", "each line flushed", "buffered")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--mission", default=str(ROOT / "missions" / "paper.yaml"))
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--time-limit-s", type=float, default=400.0)
    args = parser.parse_args()
    mission = load_mission(args.mission)
    mission = replace(mission, search=replace(mission.search, time_limit_s=args.time_limit_s))
    fly_lockstep(mission, seed=1)  # warm-up: imports, numba cache
    best = dict.fromkeys(MODES, 0.0)
    lines = 0
    for _ in range(args.repeat):
        for mode in MODES:
            with tempfile.TemporaryDirectory() as folder:
                path = Path(folder) / "events.jsonl"
                with path.open("w") as file:

                    def write(t_s: float, event: Any, file: Any = file, mode: str = mode) -> None:
                        file.write(json.dumps(event_record(t_s, event), allow_nan=False) + "\n")
                        if mode == "each line flushed":
                            file.flush()

                    cpu = time.process_time()
                    on_event = None if mode == "no log" else write
                    flight = fly_lockstep(mission, seed=1, on_event=on_event)
                    factor = flight.station.sim_time_s / (time.process_time() - cpu)
                best[mode] = max(best[mode], factor)
                lines = max(lines, path.read_text().count("\n"))
    print(f"{mission.name} cut at {args.time_limit_s:g} s, {lines} lines, best of {args.repeat}")
    for mode, factor in best.items():
        print(f"{mode:20s} {factor:6.0f}x real time per CPU s")


if __name__ == "__main__":
    main()
