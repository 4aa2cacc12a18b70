"""What a whole plan, chosen with full knowledge, can reach: the planner's yardstick.

The entry-point bound (``gcs/search/bounds.py``) ignores the turning radius and the
vehicles' starts. This asks how near to it a plan the vehicles can fly comes, with no
online planning in the way: an evolutionary search over joint plans (every vehicle's
``--waypoints`` waypoints, flown from its start in the mission, heading for the area's
centre, along the paths the `adaptive` planner models: :mod:`geometry.dubins` turns on its
turning radius, at cruise speed), whose fitness is the P90 of the first time each 50 m
cell's centre comes within the detection range (the mean breaks ties; a cell still unseen
at ``--time-limit`` counts as twice that). No migration, no conflict rule, no separation,
no guidance error: the flown system can only do worse than the plan it finds, and a
better plan may exist (the search is a heuristic).

Run: ``python bench/plan_limit.py MISSION [--restarts 2] [--generations 800]``. Prints
each restart's median, P90 and mean against the bound.
"""

from __future__ import annotations

import argparse
import math
import os
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from numpy.typing import NDArray

from gcs.campaign_stats import bound_of
from gcs.search.adaptive import SAMPLE_STEP_M, visit_cells
from gcs.search.config import SearchConfig
from gcs.search.coverage import CellRaster
from geometry.dubins import sample_path
from protocol.mission_file import Mission, load_mission
from simfleet.scenario import area_centre, start_pose

#: Cell side of the first-reached raster, metres (the coverage raster's).
CELL_M = 50.0
#: Waypoints may lie this far outside the area, metres (a turn outside it).
MARGIN_M = 300.0


class PlanEvaluator:
    """First-reached times of joint plans over the mission's area."""

    def __init__(self, mission: Mission, time_limit_s: float) -> None:
        area = mission.area
        ids = range(1, mission.swarm.size + 1)
        config = SearchConfig.from_mission(area, mission.search, ids)
        self.radius_m = config.turn_radius_m
        self.reach_m = config.detection_range_m
        self.speed_mps = config.speed_mps
        self.acceptance_m = config.acceptance_radius_m
        self.time_limit_s = time_limit_s
        self.layout = CellRaster(
            area, math.ceil(area.size_north_m / CELL_M), math.ceil(area.size_east_m / CELL_M)
        ).layout()
        # Where and how the fleet starts its vehicles (simfleet's fleet host does the same).
        centre = area_centre(mission)
        self.starts = [
            (pose.north_m, pose.east_m, pose.psi_rad)
            for pose in (start_pose(mission, i, centre) for i in ids)
        ]
        self.stamp = np.zeros(
            (self.layout.north_centres_m.size, self.layout.east_centres_m.size), dtype=np.int64
        )
        self.stamp_id = 0
        self.buffer = np.empty((200_000, 2))

    def first_reached_s(self, plan: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Per cell the first time a vehicle reaches it (inf: not by the time limit); None
        if a vehicle cannot fly its waypoints (`plan`: vehicles x waypoints x 2)."""
        reached = np.full(self.stamp.shape, math.inf)
        for (north, east, heading), waypoints in zip(self.starts, plan, strict=True):
            n, _, ok, _, _, _ = sample_path(
                north, east, heading, waypoints, self.radius_m, self.acceptance_m,
                SAMPLE_STEP_M, self.buffer,
            )  # fmt: skip
            if not ok:
                return None
            self.stamp_id += 1
            visit_cells(
                self.buffer, n, 0.0, self.speed_mps, self.time_limit_s, self.reach_m, reached,
                self.stamp, self.stamp_id, *self.layout, True,
            )  # fmt: skip
        return reached

    def times_s(self, reached: NDArray[np.float64]) -> NDArray[np.float64]:
        """First-reached times with unseen cells at twice the time limit."""
        return np.where(np.isinf(reached), 2.0 * self.time_limit_s, reached)

    def cost(self, plan: NDArray[np.float64]) -> float:
        reached = self.first_reached_s(plan)
        if reached is None:
            return math.inf
        t = self.times_s(reached)
        return float(np.percentile(t, 90) + 0.01 * t.mean())


def evolve(
    evaluator: PlanEvaluator,
    mission: Mission,
    waypoints: int,
    population: int,
    generations: int,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    """The best joint plan an elitist evolution finds (Gaussian moves of waypoints whose
    step halves every 80 generations; a waypoint dropped and a random one appended)."""
    area = mission.area
    low = np.array([area.north_m[0] - MARGIN_M, area.east_m[0] - MARGIN_M])
    high = np.array([area.north_m[1] + MARGIN_M, area.east_m[1] + MARGIN_M])
    vehicles = mission.swarm.size
    plans = [rng.uniform(low, high, size=(vehicles, waypoints, 2)) for _ in range(population)]
    costs = [evaluator.cost(p) for p in plans]
    size_m = float(np.max(high - low))
    for generation in range(generations):
        step_m = 0.2 * size_m * 0.5 ** (generation / 80)
        children = []
        for parent in plans:
            child = parent.copy()
            moved = rng.random(child.shape[:2]) < 0.25
            moved[rng.integers(vehicles), rng.integers(waypoints)] = True
            child[moved] += rng.normal(0.0, step_m, size=(int(moved.sum()), 2))
            if rng.random() < 0.2:
                v, k = rng.integers(vehicles), rng.integers(waypoints)
                child[v, k:-1] = child[v, k + 1 :].copy()
                child[v, -1] = rng.uniform(low, high)
            children.append(np.clip(child, low, high))
        everyone = plans + children
        scores = costs + [evaluator.cost(c) for c in children]
        order = np.argsort(scores, kind="stable")[:population]
        plans, costs = [everyone[i] for i in order], [scores[i] for i in order]
    return plans[0]


def main() -> None:
    parser = argparse.ArgumentParser(
        description="The best whole plan an offline evolutionary search finds for the "
        "mission, with full knowledge and ideal flight (see the module docstring)."
    )
    parser.add_argument("mission", type=Path, help="mission file (YAML)")
    parser.add_argument("--restarts", type=int, default=2, help="evolutions from seeds 0..N-1")
    parser.add_argument("--generations", type=int, default=800)
    parser.add_argument("--population", type=int, default=40)
    parser.add_argument("--waypoints", type=int, default=8, help="per vehicle")
    parser.add_argument("--time-limit", type=float, default=400.0, help="seconds")
    args = parser.parse_args()
    mission = load_mission(args.mission)
    evaluator = PlanEvaluator(mission, args.time_limit)
    starts = bound_of(mission.plan())
    # The bound: every vehicle from the entry point.
    entry = replace(starts, starts_ne=((mission.swarm.entry.north_m, mission.swarm.entry.east_m),))
    print(
        f"{mission.name}: bound median / P90 from the entry {entry.time_to_fraction_s(0.5):.1f}"
        f" / {entry.time_to_fraction_s(0.9):.1f} s, from the starts "
        f"{starts.time_to_fraction_s(0.5):.1f} / {starts.time_to_fraction_s(0.9):.1f} s"
    )
    for seed in range(args.restarts):
        plan = evolve(
            evaluator, mission, args.waypoints, args.population, args.generations,
            np.random.default_rng(seed),
        )  # fmt: skip
        reached = evaluator.first_reached_s(plan)
        assert reached is not None  # the evolution keeps flyable plans only
        t = evaluator.times_s(reached)
        p90 = np.percentile(t, 90)
        print(
            f"restart {seed}: median {np.median(t):.1f} s, P90 {p90:.1f} s "
            f"({p90 / entry.time_to_fraction_s(0.9):.2f} x the entry bound's, "
            f"{p90 / starts.time_to_fraction_s(0.9):.2f} x from the starts), "
            f"mean {t.mean():.1f} s, unseen at {args.time_limit:.0f} s "
            f"{100.0 * np.mean(np.isinf(reached)):.1f} %",
            flush=True,
        )


if __name__ == "__main__":
    main()
