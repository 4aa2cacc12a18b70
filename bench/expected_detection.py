"""Expected first detection of a uniformly placed target, pooled over seeded flights.

A campaign's first detections carry one target per seed, so 20 seeds give a P90 that
moves by tens of seconds from one set of seeds to the next. A flight without a target
gives the whole distribution at once: until its first detection a run flies the same
whether a target is there or not, so the time at which each 50 m cell's centre first
comes within the detection range (scan radius + target radius, 500 m for the paper's
sensor) of a vehicle is the first-detection time of a target centred there. This flies
the mission in lockstep (the full station and fleet) with its targets moved out of the
area, for seeds S..S+N-1 from the mission's ``search.seed``, records that time per cell
from the simulated vehicles' positions at every control step, and prints the pooled
median, 90th percentile and mean (cells still unseen at the time limit count as twice
the limit), each seed's P90, the mission's coverage bound and the closest approach of two
vehicles.

Run: ``python bench/expected_detection.py MISSION [--strategy adaptive] [--seeds 10]
[--time-limit 300] [--workers 2] [--set NAME=VALUE ...]``. ``--set`` overrides a numeric
constant of :mod:`gcs.search.adaptive` (``HORIZON=10``) in every flight: how sensitive the
pooled figures are to the planner's settings, without editing it.
"""

from __future__ import annotations

import argparse
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from numpy.typing import NDArray

from gcs.campaign_stats import bound_of
from gcs.launcher import LockstepParts, fly_lockstep
from gcs.search import adaptive
from gcs.search.config import STRATEGIES
from protocol.mission_file import Mission, Target, load_mission

#: Cell side of the first-reached raster, metres (the coverage raster's).
CELL_M = 50.0
#: Where the mission's targets are moved to, metres: far outside any area.
AWAY_M = -1.0e6


@dataclass(frozen=True)
class Flight:
    """One seed's first-reached time per cell (inf: never) and closest pair, metres."""

    seed: int
    first_reached_s: NDArray[np.float64]
    min_separation_m: float | None


def without_targets(mission: Mission, strategy: str, time_limit_s: float) -> Mission:
    """The mission with one target far outside the area and no random ones."""
    away = Target(AWAY_M, AWAY_M, target_radius_m(mission))
    world = replace(mission.world, targets=(away,), random_targets=None)
    search = replace(mission.search, strategy=strategy, time_limit_s=time_limit_s)
    return replace(mission, world=world, search=search)


def fly(
    mission_file: str,
    strategy: str,
    time_limit_s: float,
    seed: int,
    settings: dict[str, float] | None = None,
) -> Flight:
    """Fly one seed and record when each cell is first within the detection range, with
    `settings` (constants of :mod:`gcs.search.adaptive`) overridden in this process."""
    for name, value in (settings or {}).items():
        setattr(adaptive, name, value)
    mission = without_targets(load_mission(mission_file), strategy, time_limit_s)
    area = mission.area
    north = np.arange(area.north_m[0] + 0.5 * CELL_M, area.north_m[1], CELL_M)
    east = np.arange(area.east_m[0] + 0.5 * CELL_M, area.east_m[1], CELL_M)
    north_c, east_c = np.meshgrid(north, east, indexing="ij")
    first = np.full(north_c.shape, np.inf)
    # The target moved away keeps the mission's radius.
    reach_m = mission.search.scan_radius_m + mission.world.targets[0].radius_m
    reach_sq = reach_m * reach_m

    def watch(parts: LockstepParts) -> None:
        t_s = parts.host.time_s
        for p in parts.host.fleet.state.position_ned_m:
            hit = (north_c - p[0]) ** 2 + (east_c - p[1]) ** 2 <= reach_sq
            first[hit & np.isinf(first)] = t_s

    flight = fly_lockstep(mission, seed=seed, on_step=watch)
    return Flight(seed, first.ravel(), flight.truth.get("min_vehicle_separation_m"))


def parse_setting(text: str) -> tuple[str, float]:
    """``NAME=VALUE`` for a numeric upper-case constant of :mod:`gcs.search.adaptive`; the
    value keeps the constant's type (int or float)."""
    name, sep, value = text.partition("=")
    current = getattr(adaptive, name, None)
    kind = type(current)
    if not sep or not name.isupper() or not (kind is int or kind is float):
        raise argparse.ArgumentTypeError(
            f"{text!r}: want NAME=VALUE, NAME a numeric constant of gcs.search.adaptive"
        )
    try:
        return name, float(value) if kind is float else int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: {value!r} is not of type {kind.__name__}"
        ) from None


def target_radius_m(mission: Mission) -> float:
    """The radius of the mission's targets, metres (the first one's, or the drawn ones')."""
    if mission.world.random_targets is not None:
        return mission.world.random_targets.radius_m
    return mission.world.targets[0].radius_m


def main() -> None:
    parser = argparse.ArgumentParser(
        description="Expected first detection of a uniformly placed target, pooled over "
        "seeded lockstep flights without a target (see the module docstring)."
    )
    parser.add_argument("mission", type=Path, help="mission file (YAML)")
    parser.add_argument("--strategy", default="adaptive", choices=STRATEGIES)
    parser.add_argument("--seeds", type=int, default=10, help="flights (seeds S..S+N-1)")
    parser.add_argument("--time-limit", type=float, default=300.0, help="per flight, seconds")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument(
        "--set", type=parse_setting, action="append", default=[], metavar="NAME=VALUE",
        help="override a constant of gcs.search.adaptive in every flight (repeatable)",
    )  # fmt: skip
    args = parser.parse_args()
    settings = dict(args.set)
    mission = load_mission(args.mission)
    seeds = [mission.search.seed + k for k in range(args.seeds)]
    n = len(seeds)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        flights = list(
            pool.map(fly, [str(args.mission)] * n, [args.strategy] * n, [args.time_limit] * n,
                     seeds, [settings] * n)
        )  # fmt: skip
    unseen_s = 2.0 * args.time_limit
    per_flight = [
        np.where(np.isinf(f.first_reached_s), unseen_s, f.first_reached_s) for f in flights
    ]
    pooled = np.concatenate(per_flight)
    bound = bound_of(mission.plan())
    separations = [f.min_separation_m for f in flights if f.min_separation_m is not None]
    print(
        f"{mission.name} {args.strategy}{''.join(f' {k}={v}' for k, v in settings.items())}, "
        f"{len(flights)} flights: expected first detection "
        f"median {np.median(pooled):.1f} s, P90 {np.percentile(pooled, 90):.1f} s, mean "
        f"{pooled.mean():.1f} s; unseen at {args.time_limit:.0f} s "
        f"{100.0 * np.mean(pooled == unseen_s):.2f} %; bound median "
        f"{bound.time_to_fraction_s(0.5):.1f} s, P90 {bound.time_to_fraction_s(0.9):.1f} s; "
        f"closest pair {min(separations):.1f} m"
    )
    p90s = [
        f"{f.seed}:{np.percentile(t, 90):.0f}" for f, t in zip(flights, per_flight, strict=True)
    ]
    print("P90 per seed:", " ".join(p90s))


if __name__ == "__main__":
    main()
