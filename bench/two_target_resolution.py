"""How close two targets may lie before the ground station reports them as one.

Flies ``missions/two-targets.yaml`` in lockstep with its two targets moved to
(2000, 2000 - d/2) and (2000, 2000 + d/2) m, for each separation d and seed,
and prints how many estimates were made and pinpointed and each true target's
error (distance to the nearest pinpointed estimate).

Run: ``python bench/two_target_resolution.py [--separations 100,120,150,200]
[--seeds 1,2,3] [--time-limit-s 1500]``. Results: README, "The ground station".
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path

from gcs.launcher import fly_lockstep
from protocol.mission_file import Target, load_mission

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--separations", default="100,120,135,150,200,300,500")
    parser.add_argument("--seeds", default="1,2,3")
    parser.add_argument("--time-limit-s", type=float, default=1500.0)
    args = parser.parse_args()
    base = load_mission(ROOT / "missions" / "two-targets.yaml")
    search = replace(base.search, time_limit_s=args.time_limit_s)
    for d in (float(x) for x in args.separations.split(",")):
        for seed in (int(x) for x in args.seeds.split(",")):
            pair = (Target(2000.0, 2000.0 - d / 2, 250.0), Target(2000.0, 2000.0 + d / 2, 250.0))
            mission = replace(base, search=search, world=replace(base.world, targets=pair))
            station = fly_lockstep(mission, seed=seed).station
            pinned = [t for t in station.targets() if t.pinpointed_s is not None]
            errors = [
                min((math.hypot(t.north_m - e.north_m, t.east_m - e.east_m) for e in pinned),
                    default=math.inf)
                for t in pair
            ]  # fmt: skip
            print(
                f"d={d:4.0f} m seed {seed}: {station.end_reason}, {len(station.targets())} "
                f"estimates, {len(pinned)} pinpointed, errors "
                + " / ".join(f"{e:.0f}" for e in errors)
                + " m",
                flush=True,
            )


if __name__ == "__main__":
    main()
