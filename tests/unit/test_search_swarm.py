"""The swarm search end to end on synthetic readings: point-mass vehicles, no network.

A point mass flies at the Puma's trim speed straight at the head of its plan and reports
a reading every 0.2 s (5 Hz), with the exact fitness law of the primary sensor
(optionally noisy). That is enough to exercise migration, detection, roles, the to-do
list, pinpointing and the baselines through the same interface the ground station uses.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gcs.launcher import fly_lockstep
from gcs.run_log import event_record
from gcs.search import SearchConfig
from gcs.search.baselines import LawnmowerSearch
from gcs.search.chromosome import ChromosomeGrid
from gcs.search.pinpoint import BestGuess, adaptive_mutation, improve_best_guess
from gcs.search.records import (
    Detection,
    DetectionConfirmed,
    DetectionMerged,
    Pinpointed,
    RoleChange,
)
from gcs.search.strategy import SearchStrategy, make_strategy
from geometry.circles import fitness
from protocol.mission_file import Area, load_mission

AREA = Area(north_m=(0.0, 4000.0), east_m=(0.0, 4000.0))
#: The turning radius the searches plan with (721 m).
TURN_RADIUS_M = SearchConfig(area=AREA, vehicle_ids=(1,)).turn_radius_m
PAPER_TARGET = (2600.0, 2900.0)
ROOT = Path(__file__).resolve().parents[2]
SPEED_MPS = 42.08
DT_S = 0.2
# Mission seconds a lost vehicle keeps its role (SearchConfig.role_handover_s), and a step.
HANDOVER_S = 10.0 + DT_S


def config(strategy: str = "paper", vehicles: Sequence[int] = (1, 2, 3, 4)) -> SearchConfig:
    return SearchConfig(area=AREA, vehicle_ids=tuple(vehicles), strategy=strategy, seed=1)


class PointMassFleet:
    """Point-mass vehicles flying a strategy's plans and feeding it readings."""

    def __init__(
        self,
        strategy: SearchStrategy,
        vehicles: Sequence[int],
        targets: Sequence[tuple[float, float]],
        fitness_sigma: float = 0.0,
        seed: int = 0,
        target_radius_m: float = 250.0,
    ) -> None:
        self.strategy = strategy
        # Entering from the bottom-left corner, spaced apart, as in the paper's Fig. 11.
        self.position = {v: np.array([-300.0 - 150.0 * i, -300.0]) for i, v in enumerate(vehicles)}
        self.targets = np.asarray(targets, dtype=np.float64).reshape(-1, 2)
        self.fitness_sigma = fitness_sigma
        self.target_radius_m = target_radius_m
        self.rng = np.random.default_rng(seed)
        self.now_s = 0.0
        self.events: list = []

    def fitness_at(self, p: np.ndarray) -> float:
        if self.targets.size == 0:
            return 0.0
        f = float(fitness(np.hypot(*(self.targets - p).T), 250.0, self.target_radius_m).max())
        if f > 0.0 and self.fitness_sigma > 0.0:
            f = float(np.clip(f + self.rng.normal(0.0, self.fitness_sigma), 1e-3, 1.0))
        return f

    def reading(self, vehicle_id: int, p: np.ndarray) -> float:
        """What vehicle `vehicle_id`'s sensor reports at `p` (the fitness law here)."""
        return self.fitness_at(p)

    def lose(self, vehicle_id: int) -> None:
        del self.position[vehicle_id]
        self.strategy.vehicle_lost(vehicle_id, self.now_s)

    def step(self) -> None:
        for v, p in self.position.items():
            plan = self.strategy.next_waypoints(v, self.now_s, 2)
            if plan:
                d = np.array([plan[0].north_m, plan[0].east_m]) - p
                n = float(np.linalg.norm(d))
                if n > 0.0:
                    p += d / n * min(SPEED_MPS * DT_S, n)
            self.strategy.observe_reading(
                v, self.now_s, float(p[0]), float(p[1]), self.reading(v, p)
            )
        self.events.extend(self.strategy.take_events())
        self.now_s += DT_S

    def run_until(self, condition, limit_s: float) -> float:
        while not condition() and self.now_s < limit_s:
            self.step()
        return self.now_s


def fleet(
    strategy: str = "paper", vehicles: Sequence[int] = (1, 2, 3, 4), targets=(PAPER_TARGET,), **kw
):
    return PointMassFleet(
        make_strategy(config(strategy, vehicles), np.random.default_rng(1)), vehicles, targets, **kw
    )


def confirmed(f: PointMassFleet) -> bool:
    """A detection was confirmed: the swarm converges from then on."""
    return any(isinstance(e, DetectionConfirmed) for e in f.events)


def error_m(estimate, truth: tuple[float, float]) -> float:
    return math.dist((estimate.north_m, estimate.east_m), truth)


# --- the adaptive algorithm alone ---------------------------------------------------


def test_adaptive_algorithm_converges_on_the_grid_point_nearest_the_target() -> None:
    grid = ChromosomeGrid(AREA, 4)
    target = np.array(PAPER_TARGET)

    def reading_at(p: np.ndarray) -> float:
        return float(fitness(np.hypot(*(p - target)), 250.0, 250.0))

    rounds_needed = []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        # Three pinpointers set off from where a target was barely seen (fitness ~ 0.003).
        start = target + np.array([480.0, 0.0])
        positions = [start.copy() for _ in range(3)]
        best = BestGuess(grid.encode(*start), reading_at(start), *start)
        rounds = 0
        while best.code != grid.encode(*target) and rounds < 50:
            rounds += 1
            for k, p in enumerate(positions):
                goal = np.array(grid.decode(adaptive_mutation(best, grid, 250.0, 250.0, rng)))
                # Readings along the straight leg, every 8.4 m.
                leg = goal - p
                for s in np.append(np.arange(8.4, np.linalg.norm(leg), 8.4), np.linalg.norm(leg)):
                    q = p + leg * s / max(np.linalg.norm(leg), 1e-9)
                    best = improve_best_guess(best, grid, *q, reading_at(q))
                positions[k] = goal
        rounds_needed.append(rounds)
    # Measured over these seeds: median 3 rounds (of 3 legs each), worst about 10.
    assert max(rounds_needed) < 50
    assert np.median(rounds_needed) <= 5
    assert best.fitness > 0.8


def test_best_guess_moves_only_on_a_higher_fitness() -> None:
    grid = ChromosomeGrid(AREA, 4)
    best = BestGuess(grid.encode(100.0, 100.0), 0.2, 100.0, 100.0)
    assert improve_best_guess(best, grid, 3000.0, 3000.0, 0.2) is best
    better = improve_best_guess(best, grid, 3000.0, 3000.0, 0.5)
    assert (better.code, better.fitness) == (grid.encode(3000.0, 3000.0), 0.5)


# --- migration, detection and roles ---------------------------------------------------


def test_migration_first_then_search_inside_the_area() -> None:
    f = fleet(targets=())
    assert f.strategy.mode() == "migration"
    plan = f.strategy.next_waypoints(1, 0.0, 2)
    assert [w.why for w in plan] == ["migrate", "search"]
    assert AREA.contains(plan[0].north_m, plan[0].east_m)
    assert set(f.strategy.roles().values()) == {"migrate"}
    f.run_until(lambda: f.strategy.mode() != "migration", 200.0)
    assert f.strategy.mode() == "search"
    assert set(f.strategy.roles().values()) == {"search"}
    assert {e.vehicle_id for e in f.events if e.kind == "entered_area"} == {1, 2, 3, 4}


def test_a_reported_waypoint_reached_consumes_it_and_those_before_it() -> None:
    f = fleet(targets=())
    first, second = f.strategy.next_waypoints(1, 0.0, 2)
    f.strategy.waypoint_reached(1, second, 0.0)
    # The migration point was passed on the way: the vehicle counts as in the area.
    assert f.strategy.roles()[1] == "search"
    plan = f.strategy.next_waypoints(1, 0.0, 2)
    assert first not in plan and second not in plan and len(plan) == 2
    # A report for a point no longer planned changes nothing.
    f.strategy.waypoint_reached(1, first, 0.0)
    assert f.strategy.next_waypoints(1, 0.0, 2) == plan


def test_a_detection_sends_three_to_pinpoint_and_one_keeps_searching() -> None:
    f = fleet()
    f.run_until(lambda: confirmed(f), 600.0)
    roles = f.strategy.roles()
    assert sorted(roles.values()) == ["pinpoint t1"] * 3 + ["search"]
    detection = next(e for e in f.events if isinstance(e, Detection))
    # The detecting vehicle is nearest the target and joins the team.
    assert roles[detection.vehicle_id] == "pinpoint t1"
    assert f.strategy.mode() == "pinpoint"
    # Their queued plans went stale: the dispatcher is told to re-upload them.
    assert f.strategy.replan_needed() >= {v for v, r in roles.items() if r == "pinpoint t1"}
    assert f.strategy.replan_needed() == set()


def test_paper_mission_pinpoints_the_target_within_10_m_and_completes() -> None:
    f = fleet(fitness_sigma=0.03)
    f.run_until(f.strategy.done, 3600.0)
    assert f.strategy.done() and f.strategy.mode() == "complete"
    (target,) = f.strategy.targets()
    # Measured: about 3 m from the truth, pinpointed some 30 s after the detection.
    assert error_m(target, PAPER_TARGET) < 10.0
    assert target.pinpointed_s is not None and target.pinpointed_s - target.first_detected_s < 300
    assert f.strategy.coverage_fraction() > 0.95
    assert any(e.kind == "area_exhausted" for e in f.events)
    # After pinpointing everyone went back to searching.
    assert set(f.strategy.roles().values()) == {"search"}


def test_pinpointing_flies_passes_across_the_estimate_once_it_beats_the_grid() -> None:
    f = fleet()
    f.run_until(lambda: confirmed(f), 600.0)
    passes = []

    def pass_planned() -> bool:
        for v, role in f.strategy.roles().items():
            plan = f.strategy.next_waypoints(v, f.now_s, 2)
            if role == "pinpoint t1" and plan and plan[0].why == "pinpoint t1 pass":
                passes.append(plan)
        return bool(passes)

    f.run_until(pass_planned, 1500.0)
    entry, leave = passes[0]
    centre = f.strategy.targets()[0]
    # The leg runs through the estimated centre.
    u = np.array([leave.north_m - entry.north_m, leave.east_m - entry.east_m])
    c = np.array([centre.north_m - entry.north_m, centre.east_m - entry.east_m])
    assert abs(u[0] * c[1] - u[1] * c[0]) / np.linalg.norm(u) < 1.0


def test_targets_found_meanwhile_are_pinpointed_in_turn_from_the_to_do_list() -> None:
    # The second target 800 m from the first: the first's pinpoint passes see it while
    # the team is busy (seeds 0 to 3 all queue it).
    targets = [(800.0, 1000.0), (1600.0, 1100.0), (3400.0, 700.0)]
    f = fleet(targets=targets, fitness_sigma=0.02, seed=3)
    f.run_until(f.strategy.done, 3600.0)
    estimates = f.strategy.targets()
    assert len(estimates) == 3
    for estimate in estimates:
        assert min(error_m(estimate, t) for t in targets) < 15.0
    pinpointed = [e.target_id for e in f.events if isinstance(e, Pinpointed)]
    queued = [e for e in f.events if e.kind == "target_queued"]
    assert queued, "a target was detected while the team was busy"
    # The team takes the to-do list in order of detection.
    active_order = [
        int(e.new_role.removeprefix("pinpoint t"))
        for e in f.events
        if isinstance(e, RoleChange) and e.new_role.startswith("pinpoint")
    ]
    assert list(dict.fromkeys(active_order)) == sorted(set(active_order))
    assert sorted(pinpointed) == [1, 2, 3]


def test_a_lost_searcher_is_replaced_by_a_pinpointer() -> None:
    f = fleet()
    f.run_until(lambda: confirmed(f), 600.0)
    searcher = next(v for v, r in f.strategy.roles().items() if r == "search")
    f.lose(searcher)
    f.run_until(lambda: f.strategy.roles()[searcher] == "lost", f.now_s + HANDOVER_S)
    roles = f.strategy.roles()
    assert roles[searcher] == "lost"
    assert sorted(roles.values()) == ["lost", "pinpoint t1", "pinpoint t1", "search"]
    assert f.strategy.next_waypoints(searcher, f.now_s, 2) == []
    f.run_until(lambda: f.strategy.targets()[0].pinpointed_s is not None, 3600.0)
    assert error_m(f.strategy.targets()[0], PAPER_TARGET) < 10.0


def test_a_lost_pinpointer_is_replaced_by_the_nearest_searcher() -> None:
    f = fleet(vehicles=(1, 2, 3, 4, 5))
    f.run_until(lambda: confirmed(f), 600.0)
    team = [v for v, r in f.strategy.roles().items() if r == "pinpoint t1"]
    searchers = [v for v, r in f.strategy.roles().items() if r == "search"]
    assert len(team) == 3 and len(searchers) == 2
    f.lose(team[0])
    seen = len(f.events)
    f.run_until(lambda: f.strategy.roles()[team[0]] == "lost", f.now_s + HANDOVER_S)
    roles = f.strategy.roles()
    assert sum(r == "pinpoint t1" for r in roles.values()) == 3
    joined = next(v for v in searchers if roles[v] == "pinpoint t1")
    stayed = next(v for v in searchers if v != joined)
    target = f.strategy.targets()[0]

    def distance(v: int) -> float:
        return math.dist(f.position[v], (target.north_m, target.east_m))

    assert distance(joined) <= distance(stayed)
    takeover = [e for e in f.events[seen:] if isinstance(e, RoleChange)]
    assert [(e.vehicle_id, e.new_role) for e in takeover] == [
        (team[0], "lost"),
        (joined, "pinpoint t1"),
    ]
    assert takeover[1].reason == f"vehicle {team[0]} lost"


def test_a_pinpointer_silent_for_a_heartbeat_gap_keeps_its_role() -> None:
    # A lossy link drops three heartbeats in a row now and then: the watchdog calls the
    # vehicle lost, but it flies on and must not be stripped of its role.
    f = fleet()
    f.run_until(lambda: confirmed(f), 600.0)
    team = [v for v, r in f.strategy.roles().items() if r == "pinpoint t1"]
    seen = len(f.events)
    f.strategy.vehicle_lost(team[0], f.now_s)
    f.run_until(lambda: False, f.now_s + 3.0)
    f.strategy.vehicle_found(team[0], f.now_s)
    f.events.extend(f.strategy.take_events())
    assert not [e for e in f.events[seen:] if isinstance(e, RoleChange)]
    assert f.strategy.roles()[team[0]] == "pinpoint t1"


def test_a_vehicle_found_again_searches() -> None:
    f = fleet(targets=())
    f.run_until(lambda: f.now_s > 30.0, 100.0)
    f.strategy.vehicle_lost(2, f.now_s)
    f.strategy.next_waypoints(1, f.now_s + HANDOVER_S, 2)
    assert f.strategy.roles()[2] == "lost"
    f.strategy.vehicle_found(2, f.now_s + HANDOVER_S)
    assert f.strategy.roles()[2] == "search"
    assert 2 in f.strategy.replan_needed()
    assert f.strategy.next_waypoints(2, f.now_s, 2)


# --- baselines ------------------------------------------------------------------------


def _fly_lanes(f: PointMassFleet, until_s: float, lose: dict[float, int] | None = None):
    """Fly until every lane end handed out has been reached; the lanes and who reached
    each end (vehicle, time), keyed by (north_m, east_m)."""
    reached: dict[tuple[float, float], tuple[int, float]] = {}
    planned: set[tuple[float, float]] = set()
    lose = dict(lose or {})
    while f.now_s < until_s:
        for at_s in [t for t in lose if t <= f.now_s]:
            f.lose(lose.pop(at_s))
        searching = False
        for v, p in f.position.items():
            for w in f.strategy.next_waypoints(v, f.now_s, 2):
                if w.why == "search":
                    planned.add((w.north_m, w.east_m))
                    searching = True
            for end in planned - reached.keys():
                if math.dist(end, p) <= 200.0:
                    reached[end] = (v, f.now_s)
        # Done once no plan holds a lane point (the lanes are all handed out) and every
        # lane end handed out has been reached.
        if not searching and not lose and planned <= reached.keys():
            break
        f.step()
    return planned, reached


def test_lawnmower_lanes_are_one_sweep_width_apart_and_every_lane_is_flown() -> None:
    f = fleet("lawnmower", targets=())
    # No migration point first: the lane start leads in (a migration point took the
    # vehicle into the area and then back out to its lane start).
    assert [w.why for w in f.strategy.next_waypoints(1, 0.0, 2)] == ["search", "search"]
    planned, reached = _fly_lanes(f, 1200.0)
    # W = 2 (scan 250 m + target 250 m): four lanes over 4 km, the outer ones W/2 in,
    # each end one acceptance radius beyond the edge.
    lanes = sorted({east for _, east in planned})
    assert lanes == [500.0, 1500.0, 2500.0, 3500.0]
    assert {north for north, _ in planned} == {-200.0, 4200.0}
    assert planned == reached.keys()
    # One lane per vehicle, each flown by the vehicle whose strip it is (west to east).
    assert {east: reached[(4200.0, east)][0] for east in lanes} == dict(
        zip(lanes, (1, 2, 3, 4), strict=True)
    )


def test_lawnmower_skips_a_lane_a_u_turn_cannot_reach_and_comes_back_for_it() -> None:
    wide = Area(north_m=(0.0, 3000.0), east_m=(0.0, 6000.0))
    mower = LawnmowerSearch(wide, (1,), 1000.0, 200.0, TURN_RADIUS_M)
    at = (-500.0, 0.0)
    lanes = []
    while (point := mower.next_point(1, *at)) is not None:
        if point[1] != at[1]:
            lanes.append(point[1])
        at = point
    # Six lanes 1000 m apart, a turning diameter of 1442 m: never to the next lane over
    # (a U-turn tighter than the turning circle); the skipped ones on the way back.
    assert lanes == [500.0, 2500.0, 4500.0, 1500.0, 3500.0, 5500.0]
    assert all(abs(b - a) >= 2.0 * TURN_RADIUS_M for a, b in itertools.pairwise(lanes))


def test_lawnmower_leads_a_vehicle_from_the_side_onto_its_first_lane_by_a_quarter_turn() -> None:
    mower = LawnmowerSearch(AREA, (1, 2), 1000.0, 200.0, TURN_RADIUS_M)
    # Vehicle 2's strip is the east half; it comes along the south edge from the west.
    points = [mower.next_point(2, -300.0, 900.0) for _ in range(3)]
    # A radius to its side of the lane start, then a radius up the lane, then the far end.
    assert points == [
        (-200.0, 2500.0 - TURN_RADIUS_M),
        (-200.0 + TURN_RADIUS_M, 2500.0),
        (4200.0, 2500.0),
    ]
    # From in line with the lane (within a radius of it), straight at the start.
    assert mower.next_point(1, -300.0, 300.0) == (-200.0, 500.0)


def test_lawnmower_lanes_of_a_lost_vehicle_are_taken_over() -> None:
    f = fleet("lawnmower", targets=())
    # Vehicle 1 is lost a minute in, on its way up the westernmost lane.
    planned, reached = _fly_lanes(f, 1200.0, lose={60.0: 1})
    assert planned == reached.keys()
    by, when_s = reached[(4200.0, 500.0)]
    assert by != 1 and when_s > 60.0


def test_random_search_covers_most_of_the_area_in_time() -> None:
    f = fleet("random", targets=())
    f.run_until(lambda: f.strategy.coverage_fraction() > 0.9, 3600.0)
    assert f.strategy.coverage_fraction() > 0.9
    assert all(f.strategy.next_waypoints(v, f.now_s, 2)[0].why == "search" for v in (1, 2, 3, 4))


@pytest.mark.parametrize("strategy", ["adaptive", "lawnmower", "random"])
def test_baselines_pinpoint_like_the_paper(strategy: str) -> None:
    f = fleet(strategy, fitness_sigma=0.02)
    f.run_until(lambda: any(t.pinpointed_s for t in f.strategy.targets()), 3600.0)
    (target,) = f.strategy.targets()
    assert error_m(target, PAPER_TARGET) < 10.0


# --- determinism and records ------------------------------------------------------------


def test_same_seed_same_run() -> None:
    def trace() -> list:
        f = fleet(fitness_sigma=0.02)
        f.run_until(lambda: f.now_s > 250.0, 250.0)
        return [event_record(e.now_s, e) for e in f.events]

    assert trace() == trace()


def test_events_are_json_records_with_a_kind() -> None:
    f = fleet()
    f.run_until(lambda: any(t.pinpointed_s for t in f.strategy.targets()), 1200.0)
    records = [event_record(e.now_s, e) for e in f.events]
    kinds = {r["kind"] for r in records}
    assert {"EnteredArea", "Detection", "RoleChange", "EstimateUpdate", "Pinpointed"} <= kinds
    assert all("now_s" in r for r in records)
    json.dumps(records)


# --- when the search is complete ---------------------------------------------------------


@pytest.mark.parametrize(
    ("strategy", "bits_per_axis", "taboo_radius_m"),
    [("paper", 1, 200.0), ("random", 1, 200.0), ("lawnmower", 1, 200.0), ("paper", 4, 3000.0)],
)
def test_a_grid_too_coarse_for_the_sensor_ends_only_once_its_ground_is_covered(
    strategy: str, bits_per_axis: int, taboo_radius_m: float
) -> None:
    # One bit per axis: four grid points 2000 m apart; or a 3000 m taboo radius that rules
    # out most grid points after a few readings. Either leaves most of the area unseen,
    # the corner target among it; the old test ("no grid point left") ended the search
    # complete at about a third of the area.
    coarse = SearchConfig(
        area=AREA,
        vehicle_ids=(1, 2, 3, 4),
        strategy=strategy,
        seed=1,
        bits_per_axis=bits_per_axis,
        taboo_radius_m=taboo_radius_m,
    )
    corner = (200.0, 3800.0)
    f = PointMassFleet(
        make_strategy(coarse, np.random.default_rng(1)), (1, 2, 3, 4), [corner], fitness_sigma=0.02
    )
    f.run_until(f.strategy.done, 3600.0)
    assert f.strategy.done()
    assert f.strategy.coverage_fraction() == 1.0
    (target,) = f.strategy.targets()
    assert target.pinpointed_s is not None and error_m(target, corner) < 15.0
    exhausted = next(e for e in f.events if e.kind == "area_exhausted")
    assert exhausted.coverage_fraction == 1.0


def test_ground_given_up_as_out_of_reach_is_not_planned_again_and_the_search_ends() -> None:
    f = fleet(targets=())
    f.run_until(lambda: f.now_s > 60.0, 100.0)
    given_up = f.strategy.next_waypoints(1, f.now_s, 2)[0]
    f.strategy.waypoint_unreachable(1, given_up, f.now_s)
    assert 1 in f.strategy.replan_needed()
    planned = []
    while not f.strategy.done() and f.now_s < 3600.0:
        planned += [w for v in f.position for w in f.strategy.next_waypoints(v, f.now_s, 2)]
        f.step()
    assert f.strategy.done()
    assert given_up not in planned
    assert all(
        math.dist((w.north_m, w.east_m), (given_up.north_m, given_up.east_m)) > 200.0
        for w in planned
        if w.why in ("search", "sweep")
    )


def test_a_target_of_another_radius_than_assumed_is_never_pinpointed_off_its_centre() -> None:
    # A 350 m target read as the assumed 250 m one fits with a sigma of a few metres,
    # about 110 m off: the old criterion pinpointed it there (112 m and 237 m off, as two
    # targets). The fit with the radius free shows the model does not explain it.
    f = fleet(fitness_sigma=0.02, target_radius_m=350.0)
    f.run_until(lambda: f.now_s > 1200.0, 1200.0)
    assert f.strategy.targets(), "the target was seen"
    assert any(e.kind == "estimate" for e in f.events)
    for event in f.events:
        if isinstance(event, Pinpointed):
            assert math.dist((event.north_m, event.east_m), PAPER_TARGET) < 15.0


# --- a sensor that errs --------------------------------------------------------------


class ErringFleet(PointMassFleet):
    """Point masses whose sensor errs where told to, else reads the exact fitness.

    Parameters
    ----------
    false_alarms : sequence of (vehicle_id, time_s, fitness)
        Readings that report `fitness` whatever is below.
    misses : sequence of (vehicle_id, from_s, to_s)
        Every reading of that vehicle in ``[from_s, to_s)`` reads 0.
    """

    def __init__(self, *args, false_alarms=(), misses=(), **kw) -> None:
        super().__init__(*args, **kw)
        self.false_alarms = {(v, round(t / DT_S)): value for v, t, value in false_alarms}
        self.misses = misses

    def reading(self, vehicle_id: int, p: np.ndarray) -> float:
        step = round(self.now_s / DT_S)
        if (vehicle_id, step) in self.false_alarms:
            return self.false_alarms[(vehicle_id, step)]
        if any(v == vehicle_id and t0 <= self.now_s < t1 for v, t0, t1 in self.misses):
            return 0.0
        return super().reading(vehicle_id, p)


def erring_fleet(targets=(), **kw) -> ErringFleet:
    vehicles = (1, 2, 3, 4)
    return ErringFleet(
        make_strategy(config("paper", vehicles), np.random.default_rng(1)), vehicles, targets, **kw
    )


def test_a_false_alarm_is_not_declared_a_target_and_its_vehicles_search_again() -> None:
    # Vehicle 1's false alarm reads 0.6 between zeros: ruled out at once. Vehicle 2's
    # reads 0.1, as a target's edge could: a searcher looks again, sees nothing.
    f = erring_fleet(false_alarms=[(1, 60.0, 0.6), (2, 90.0, 0.1)])
    f.run_until(lambda: f.now_s > 400.0, 400.0)
    kinds = [e.kind for e in f.events]
    assert kinds.count("detection") == 2
    assert kinds.count("detection_rejected") == 2
    assert "detection_confirmed" not in kinds and "pinpointed" not in kinds
    assert f.strategy.targets() == []
    looks = [e for e in f.events if isinstance(e, RoleChange) and e.new_role.startswith("confirm")]
    assert [e.new_role for e in looks] == ["confirm t2"]
    assert not any(isinstance(e, RoleChange) and "pinpoint" in e.new_role for e in f.events)
    # The looker is back searching, and so is everyone.
    assert set(f.strategy.roles().values()) == {"search"}
    assert f.strategy.mode() == "search"


def test_missed_readings_do_not_lose_the_target() -> None:
    # The detecting pass reads one positive, then misses everything for 5 s: the
    # detection stays unconfirmed, gets a second look, and the target is pinpointed.
    probe = fleet()
    probe.run_until(lambda: bool(probe.strategy.targets()), 600.0)
    detection = next(e for e in probe.events if isinstance(e, Detection))
    f = erring_fleet(
        targets=(PAPER_TARGET,),
        misses=[(detection.vehicle_id, detection.now_s + 0.1, detection.now_s + 5.0)],
    )
    f.run_until(lambda: any(t.pinpointed_s for t in f.strategy.targets()), 1800.0)
    kinds = [e.kind for e in f.events]
    assert "detection_rejected" not in kinds
    assert any(isinstance(e, RoleChange) and e.new_role == "confirm t1" for e in f.events)
    (estimate,) = f.strategy.targets()
    assert estimate.pinpointed_s is not None
    # Found, not lost; but the outage's zeros the fit keeps (predicted under the outlier
    # threshold, 0.3) pull it: measured 33 m off, where the exact sensor's run is under
    # 1 m (see the README, "Robust fit").
    assert error_m(estimate, PAPER_TARGET) < 50.0


def test_a_detection_whose_estimate_lands_on_a_pinpointed_target_is_merged_into_it() -> None:
    # The noisy sensor's seed 30 (lockstep): target 1 pinpointed at 194 s; a detection
    # started by a noisy reading 850 m away at 94 s fits its way onto target 1, and was
    # confirmed at 289 s, held the pinpointers to 573 s and was reported as a second
    # target. Now it is merged at 285 s, before its confirmation.
    mission = load_mission(ROOT / "missions" / "paper-random-noisy.yaml")
    mission = replace(mission, search=replace(mission.search, time_limit_s=300.0))
    events: list = []
    flight = fly_lockstep(mission, seed=30, on_event=lambda t, event: events.append(event))
    (pinned,) = [e for e in events if isinstance(e, Pinpointed)]
    (merged,) = [e for e in events if isinstance(e, DetectionMerged)]
    assert merged.into_target_id == pinned.target_id != merged.target_id
    assert merged.distance_m + merged.sigma_m <= mission.search.target_radius_m
    assert not [
        e for e in events if isinstance(e, DetectionConfirmed) and e.target_id == merged.target_id
    ]
    known = [t.target_id for t in flight.station.strategy.targets()]
    assert pinned.target_id in known and merged.target_id not in known
