"""The swarm keeps apart: separation measured and reported, vehicles avoided and deconflicted."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gcs.campaign import Task, row_of
from gcs.campaign_stats import separation_table
from gcs.launcher import RunOutcome, fly_lockstep, format_score
from gcs.layers import LAYER_SPACING_M, layer_offset_m
from gcs.score import COLLISION_SEPARATION_M, SAFE_SEPARATION_M
from gcs.search import SearchConfig
from gcs.search.baselines import RandomSearch
from gcs.search.chromosome import ChromosomeGrid
from gcs.search.config import STRATEGIES
from gcs.search.conflicts import (
    CONFLICT_M,
    HORIZON_S,
    INTENT_SAMPLES,
    INTENT_STEP_S,
    LAYER_SLACK_S,
    ConflictProbe,
    Track,
    closest_approach_along,
)
from gcs.search.coverage import Coverage
from gcs.search.strategy import SwarmSearch, make_strategy
from protocol.mission_file import Area, load_mission
from simfleet.fleet_host import FleetHost
from simfleet.guidance import Waypoint
from simfleet.model import S, discretise, puma_model
from simfleet.puma_data import load_puma_tables
from simfleet.sim import (
    DEFAULT_CONTROL_DT_S,
    DEFAULT_PHYSICS_SUBSTEPS,
    Fleet,
    StartPose,
    VehicleConfig,
)
from simfleet.vehicle import ALTITUDE_BAND_M
from simfleet.world import World

ROOT = Path(__file__).resolve().parents[2]
ALT_M = 1228.65
SPEED_MPS = 42.08


@pytest.fixture(scope="module")
def dm():
    return discretise(
        puma_model(load_puma_tables()), DEFAULT_CONTROL_DT_S, DEFAULT_PHYSICS_SUBSTEPS
    )


def head_on(dm, avoidance: bool, above_m: float = 0.0) -> tuple[Fleet, list[float]]:
    """Two Pumas 4 km apart on reciprocal tracks through one point, the second `above_m`
    higher; 120 s flown."""
    starts = [
        StartPose(0.0, 0.0, ALT_M, 0.0),
        StartPose(4000.0, 0.0, ALT_M + above_m, math.pi),
    ]
    fleet = Fleet(
        dm, World(), starts, VehicleConfig(avoidance_enabled=avoidance), np.random.default_rng(0)
    )
    fleet.set_route(0, [Waypoint(5000.0, 0.0)])
    fleet.set_route(1, [Waypoint(-1000.0, 0.0, altitude_m=ALT_M + above_m)])
    offsets: list[float] = []
    for _ in range(round(120.0 / dm.control_dt_s)):
        fleet.step()
        offsets.extend(fleet.state.heading_offset_rad.tolist())
    return fleet, offsets


def test_separation_is_the_closest_approach_of_two_vehicles_between_steps(dm) -> None:
    # Without avoidance, head on at 84 m/s: the closest approach falls between two
    # samples of the 0.2 s step (16.8 m apart), and the fleet still finds it.
    fleet, _ = head_on(dm, avoidance=False)
    sep = fleet.separation
    assert sep.pair == (0, 1)
    assert sep.distance_m < 1.0
    assert sep.time_s == pytest.approx(4000.0 / (2 * SPEED_MPS), abs=1.0)


def test_two_vehicles_head_on_see_each_other_and_both_turn_right(dm) -> None:
    # Seen 300 m off at 84 m/s closing, 3.6 s before impact: the turns open them by
    # about 25 m, enough to miss; the station's layers and detours do the rest.
    fleet, offsets = head_on(dm, avoidance=True)
    assert fleet.separation.distance_m > COLLISION_SEPARATION_M
    # Dead ahead of each other: the rules of the air's tie-break, both turn starboard.
    assert max(offsets) == pytest.approx(math.pi / 2) and min(offsets) == 0.0
    # No dance: once past, both fly on to their waypoints and the sensors are clear.
    assert (fleet.state.heading_offset_rad == 0.0).all()
    assert fleet.state.position_ned_m[0, 0] > 3000.0 > 1000.0 > fleet.state.position_ned_m[1, 0]


def test_a_vehicle_a_layer_above_is_outside_the_beam_and_nobody_turns(dm) -> None:
    # Vertical separation does the work: no manoeuvre that could turn a vehicle into
    # an obstacle for an aircraft passing 110 m above.
    fleet, offsets = head_on(dm, avoidance=True, above_m=LAYER_SPACING_M)
    assert max(offsets) == min(offsets) == 0.0
    assert fleet.separation.distance_m == pytest.approx(LAYER_SPACING_M, abs=5.0)


def test_vehicles_flying_abreast_see_each_other_but_do_not_turn(dm) -> None:
    # 150 m apart on parallel tracks, as a swarm starts: in view, never closing.
    starts = [StartPose(0.0, 0.0, ALT_M, 0.0), StartPose(0.0, 150.0, ALT_M, 0.0)]
    fleet = Fleet(dm, World(), starts, VehicleConfig(), np.random.default_rng(0))
    for v in range(2):
        fleet.set_route(v, [Waypoint(5000.0, 150.0 * v)])
    for _ in range(round(30.0 / dm.control_dt_s)):
        fleet.step()
        assert (fleet.state.heading_offset_rad == 0.0).all()
    assert fleet.state.proximity.starboard_alert[0] and fleet.state.proximity.port_alert[1]
    assert fleet.separation.distance_m == pytest.approx(150.0, abs=1.0)


def test_truth_and_score_report_the_closest_approach_of_two_vehicles() -> None:
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    host = FleetHost(mission)
    host.advance_to(5.0)
    truth = host.truth()
    spacing_m = mission.swarm.spacing_m
    # They start abreast at the swarm's spacing, each heading for the area's centre.
    assert 0.9 * spacing_m < truth["min_vehicle_separation_m"] <= spacing_m
    a, b = truth["min_vehicle_separation_pair"]
    assert b == a + 1
    assert 0.0 <= truth["min_vehicle_separation_time_s"] <= 5.0
    report = {
        "mission": "m", "end_reason": "complete", "sim_time_s": 5.0, "wall_time_s": 1.0,
        "coverage_fraction": 0.0,
    }  # fmt: skip
    near = {**truth, "min_vehicle_separation_m": 4.5, "min_vehicle_separation_pair": [1, 4]}
    assert "two vehicles: 4.5 m, 1 and 4" in format_score(RunOutcome(report, near, []))
    assert "(COLLISION)" in format_score(RunOutcome(report, near, []))
    apart = format_score(RunOutcome(report, truth, []))
    assert "closest approach of two vehicles" in apart and "(no collision)" in apart


def test_campaign_rows_and_summary_count_close_approaches() -> None:
    report = {
        "complete": False, "end_reason": "time limit", "sim_time_s": 600.0, "targets": [],
        "distance_flown_m": {"1": 1.0}, "waypoints_sent": {"1": 1},
    }  # fmt: skip
    rows = [
        row_of(Task(s, seed), report, {"min_vehicle_separation_m": d}, [])
        for s, seed, d in [("paper", 1, 4.5), ("paper", 2, 60.0), ("paper", 3, 250.0)]
    ]
    assert [r["min_separation_m"] for r in rows] == ["4.50", "60.00", "250.00"]
    table = separation_table(rows, ("paper",))
    assert "| paper | 3 | 4.5 | 60.0 | 1 | 2 |" in table


def test_a_conflict_is_two_tracks_closing_nearer_than_the_limit() -> None:
    probe = ConflictProbe()
    for t in (0.0, 1.0):  # head on, 3 km apart, 84 m/s closing: CPA 0 m in 35 s
        probe.report(1, t, SPEED_MPS * t, 0.0)
        probe.report(2, t, 3000.0 - SPEED_MPS * t, 20.0)
    assert probe.conflicts() == []  # beyond the horizon
    for t in (10.0, 11.0):
        probe.report(1, t, SPEED_MPS * t, 0.0)
        probe.report(2, t, 3000.0 - SPEED_MPS * t, 20.0)
    assert probe.conflicts() == [(1, 2)]
    assert not probe.clear(1)
    # The detour is ahead and to the right of each: east for the northbound one.
    track = probe.track(1)
    assert track is not None
    north_m, east_m = track.detour()
    assert north_m > track.north_m and east_m > track.east_m + CONFLICT_M


@pytest.mark.parametrize(
    ("layers_m", "since_s", "conflict"),
    [
        # A layer apart, both there (22 s at 2.5 m/s, and the slack): no conflict.
        ({1: -55.0, 2: 55.0}, 22.0 + LAYER_SLACK_S, False),
        ({1: -55.0, 2: 55.0}, 21.0 + LAYER_SLACK_S, True),  # maybe still on the way
        ({1: -55.0, 2: -55.0}, 100.0, True),  # one layer: probed as ever
        ({1: -55.0}, 100.0, True),  # vehicle 2's layer unknown: taken to share it
    ],
)
def test_vehicles_a_layer_apart_are_in_conflict_only_until_they_reach_their_layers(
    layers_m: dict[int, float], since_s: float, conflict: bool
) -> None:
    # Head on, 2 km apart (straight on they meet in 24 s), `since_s` after each was
    # first heard.
    probe = ConflictProbe(layers_m, climb_rate_mps=2.5)
    for v in (1, 2):
        probe.report(v, 0.0, 0.0, 0.0)
    for t, k in ((since_s - 1.0, 0.0), (since_s, 1.0)):
        probe.report(1, t, SPEED_MPS * k, 0.0)
        probe.report(2, t, 2000.0 - SPEED_MPS * k, 0.0)
    assert (probe.conflicts() == [(1, 2)]) is conflict
    assert probe.clear(1) is not conflict
    assert probe.layered_apart(1, 2) is not conflict


def test_a_detour_ends_once_the_two_vehicles_are_on_their_layers() -> None:
    # Head on from 5.9 km: within the horizon from 40 s, while maybe still on the way to
    # layers a layer apart (there 22 s in, and the 30 s slack); they fly on at each other
    # (1 km apart at 58 s), and the detours end.
    area = Area(north_m=(0.0, 7000.0), east_m=(0.0, 4000.0))
    config = SearchConfig(area=area, vehicle_ids=(1, 2), seed=1, layers_m=((1, -55.0), (2, 55.0)))
    strategy = make_strategy(config, np.random.default_rng(1))

    def fly(t0_s: float, t1_s: float) -> dict[int, str]:
        t = t0_s
        for t in np.arange(t0_s, t1_s, 0.2):
            strategy.observe_reading(1, t, 500.0 + SPEED_MPS * t, 2000.0, 0.0)
            strategy.observe_reading(2, t, 6400.0 - SPEED_MPS * t, 2000.0, 0.0)
        return {v: strategy.next_waypoints(v, t, 2)[0].why for v in (1, 2)}

    assert fly(0.0, 51.0) == {1: "detour", 2: "detour"}
    assert fly(51.0, 58.0) == {1: "search", 2: "search"}


def test_both_vehicles_of_a_conflict_get_a_detour_at_the_head_of_their_plans() -> None:
    area = Area(north_m=(0.0, 4000.0), east_m=(0.0, 4000.0))
    strategy = make_strategy(
        SearchConfig(area=area, vehicle_ids=(1, 2), seed=1), np.random.default_rng(1)
    )
    t = 0.0
    for t in np.arange(0.0, 12.0, 0.2):  # both in the area, head on along east = 2000
        strategy.observe_reading(1, t, 500.0 + SPEED_MPS * t, 2000.0, 0.0)
        strategy.observe_reading(2, t, 3500.0 - SPEED_MPS * t, 2000.0, 0.0)
    plans = {v: strategy.next_waypoints(v, t, 2) for v in (1, 2)}
    assert [plans[v][0].why for v in (1, 2)] == ["detour", "detour"]
    assert plans[1][0].east_m > 2000.0 > plans[2][0].east_m  # both turned right
    assert strategy.replan_needed() >= {1, 2}


def test_a_vehicle_on_a_detour_is_turned_again_for_a_conflict_with_a_third() -> None:
    # Vehicles 1 and 2 head on, both on their detours (the readings go on straight); then
    # vehicle 3 crosses vehicle 1's track from the east, to meet it at 24 s. Flying its
    # detour from vehicle 2 straight, vehicle 1 would not turn for vehicle 3.
    area = Area(north_m=(0.0, 4000.0), east_m=(0.0, 4000.0))
    strategy = make_strategy(
        SearchConfig(area=area, vehicle_ids=(1, 2, 3), seed=1), np.random.default_rng(1)
    )
    for t in np.arange(0.0, 12.0, 0.2):
        strategy.observe_reading(1, t, 500.0 + SPEED_MPS * t, 2000.0, 0.0)
        strategy.observe_reading(2, t, 3500.0 - SPEED_MPS * t, 2000.0, 0.0)
    first = strategy.next_waypoints(1, 12.0, 2)[0]
    assert first.why == "detour"
    t = 12.0
    for t in np.arange(12.0, 14.6, 0.2):
        strategy.observe_reading(1, t, 500.0 + SPEED_MPS * t, 2000.0, 0.0)
        strategy.observe_reading(2, t, 3500.0 - SPEED_MPS * t, 2000.0, 0.0)
        strategy.observe_reading(3, t, 1510.0, 2000.0 + SPEED_MPS * (24.0 - t), 0.0)
    plans = {v: strategy.next_waypoints(v, t, 2) for v in (1, 2, 3)}
    assert [plans[v][0].why for v in (1, 2, 3)] == ["detour", "detour", "detour"]
    # Vehicle 1's detour is a new one from where it is now, in place of the first.
    assert (plans[1][0].north_m, plans[1][0].east_m) != (first.north_m, first.east_m)
    assert plans[1][0].north_m > 500.0 + SPEED_MPS * t
    assert plans[1][1].why != "detour"


def test_migration_points_differ_and_are_dropped_on_entering_the_area() -> None:
    area = Area(north_m=(0.0, 4000.0), east_m=(0.0, 4000.0))
    ids = (1, 2, 3, 4)
    strategy = make_strategy(
        SearchConfig(area=area, vehicle_ids=ids, seed=1), np.random.default_rng(1)
    )
    starts = {v: (-300.0, -300.0 + 150.0 * (v - 1)) for v in ids}
    for v, (n, e) in starts.items():
        strategy.observe_reading(v, 0.0, n, e, 0.0)
    heads = {v: strategy.next_waypoints(v, 0.0, 2)[0] for v in ids}
    assert all(w.why == "migrate" for w in heads.values())
    points = [(w.north_m, w.east_m) for w in heads.values()]
    assert min(math.dist(p, q) for p in points for q in points if p != q) > 200.0
    # Vehicle 4 crosses the area's edge long before its migration point: it is dropped.
    strategy.replan_needed()
    strategy.observe_reading(4, 5.0, 10.0, 150.0, 0.0)
    assert 4 in strategy.replan_needed()
    assert all(w.why != "migrate" for w in strategy.next_waypoints(4, 5.0, 3))


def test_altitude_layers_are_100_m_apart_and_flown_as_gentle_climbs(dm) -> None:
    offsets = [layer_offset_m(v, 4) for v in (1, 2, 3, 4)]
    assert sorted(offsets) == pytest.approx([-165.0, -55.0, 55.0, 165.0])
    # Neighbouring ids (abreast at the start) leave the mission altitude in opposite
    # directions, so they are a layer apart after half the climb to the nearest ones.
    assert offsets == pytest.approx([-55.0, 55.0, -165.0, 165.0])
    assert all(a * b < 0.0 for a, b in itertools.pairwise(offsets))
    assert min(abs(a - b) for a in offsets for b in offsets if a != b) == LAYER_SPACING_M
    assert LAYER_SPACING_M >= 100.0
    # More vehicles than layers: the ids share them in turn, none beyond +-165 m.
    assert layer_offset_m(5, 8) == layer_offset_m(1, 8)
    assert max(abs(layer_offset_m(v, 8)) for v in range(1, 9)) == 165.0
    assert [layer_offset_m(v, 2) for v in (1, 2)] == [-55.0, 55.0]
    assert [layer_offset_m(v, 3) for v in (1, 2, 3)] == [0.0, -110.0, 110.0]
    # The vehicles accept the highest layer, and climb to it from trim at the
    # climb-rate limit within the small perturbations of the linear model.
    assert max(offsets) <= ALTITUDE_BAND_M
    config = VehicleConfig()
    fleet = Fleet(dm, World(), [StartPose(0.0, 0.0, ALT_M)], config, np.random.default_rng(0))
    fleet.set_route(0, [Waypoint(20000.0, 0.0, altitude_m=ALT_M + max(offsets))])
    worst = np.zeros(9)
    for _ in range(round(100.0 / dm.control_dt_s)):
        fleet.step()
        np.maximum(worst, np.abs(fleet.state.x[0]), out=worst)
    assert -fleet.state.position_ned_m[0, 2] == pytest.approx(ALT_M + max(offsets), abs=1.0)
    assert math.degrees(worst[S.THETA]) < 5.0 and math.degrees(worst[S.PHI]) < 25.0
    assert worst[S.W] < 1.2 * config.climb_rate_mps


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("seed", [3, 8, 13])
def test_lockstep_runs_keep_vehicles_apart_and_clear_of_obstacles(strategy: str, seed: int) -> None:
    """Over seeds and every strategy (the paper's set-up with a random target, the
    first 300 s: migration, search and pinpointing), no two vehicles come within the
    100 m goal (the altitude layers) and none touches an obstacle."""
    mission = load_mission(ROOT / "missions" / "paper-random.yaml")
    mission = replace(
        mission, search=replace(mission.search, strategy=strategy, time_limit_s=300.0)
    )
    truth = fly_lockstep(mission, seed=seed).truth
    assert truth["min_vehicle_separation_m"] > SAFE_SEPARATION_M
    assert min(truth["min_obstacle_clearance_m"].values()) > 0.0


def probe_with(tracks: dict[int, tuple[float, float, float, float]]) -> ConflictProbe:
    """A probe whose vehicles are at (north, east) now, flying (velocity north, east)."""
    probe = ConflictProbe()
    for v, (n, e, vn, ve) in tracks.items():
        probe.report(v, 0.0, n - vn, e - ve)
        probe.report(v, 1.0, n, e)
    return probe


def test_a_vehicle_whose_intent_turns_away_is_not_a_conflict() -> None:
    # Head on, 2 km apart: straight on they meet in 24 s.
    probe = probe_with({1: (0.0, 0.0, SPEED_MPS, 0.0), 2: (2000.0, 0.0, -SPEED_MPS, 0.0)})
    assert probe.conflicts() == [(1, 2)]
    # Vehicle 1's plan turns it east at once: a quarter circle of 720 m, then on east.
    t_s = INTENT_STEP_S * np.arange(INTENT_SAMPLES)
    angle = np.minimum(SPEED_MPS * t_s / 720.0, 0.5 * math.pi)
    along_m = np.maximum(SPEED_MPS * t_s - 720.0 * 0.5 * math.pi, 0.0)
    turning = np.stack([720.0 * np.sin(angle), 720.0 * (1.0 - np.cos(angle)) + along_m], axis=1)
    assert probe.conflicts({1: turning}) == []
    t, d = closest_approach_along(turning, probe_track(probe, 2).projected())
    assert 0.0 < t <= HORIZON_S and d >= CONFLICT_M


def test_an_intent_turning_toward_another_is_a_conflict_straight_lines_miss() -> None:
    # Flying north on tracks 840 m apart, vehicle 2 840 m behind: straight on they never
    # close.
    probe = probe_with({1: (0.0, 0.0, SPEED_MPS, 0.0), 2: (-840.0, 840.0, SPEED_MPS, 0.0)})
    assert probe.conflicts() == []
    # Vehicle 1's plan takes it east, across vehicle 2's track just as it gets there.
    t_s = INTENT_STEP_S * np.arange(INTENT_SAMPLES)
    across = np.stack([np.zeros_like(t_s), SPEED_MPS * t_s], axis=1)
    assert probe.conflicts({1: across}) == [(1, 2)]
    assert not probe.clear(2, {1: across}) and probe.clear(2)


def probe_track(probe: ConflictProbe, vehicle_id: int) -> Track:
    track = probe.track(vehicle_id)
    assert track is not None
    return track


def test_abreast_vehicles_turn_away_from_each_other_along_the_miss_vector() -> None:
    # Northbound 350 m abreast, vehicle 1 to the west; its plan converges on vehicle 2's
    # track at 30 degrees.
    probe = probe_with({1: (0.0, 0.0, SPEED_MPS, 0.0), 2: (0.0, 350.0, SPEED_MPS, 0.0)})
    t_s = INTENT_STEP_S * np.arange(INTENT_SAMPLES)
    converging = SPEED_MPS * np.stack([np.cos(0.5236) * t_s, np.sin(0.5236) * t_s], axis=1)
    intents = {1: converging}
    assert probe.conflicts(intents) == [(1, 2)]
    assert probe.turn_side(1, 2, intents) == -1  # west, away from vehicle 2
    assert probe.turn_side(2, 1, intents) == 1  # east, away from vehicle 1
    north_m, east_m = probe_track(probe, 1).detour(-1)
    assert north_m > 0.0 and east_m < -CONFLICT_M


class ScriptedIntents:
    """Each vehicle's intent as given (an `IntentSource` with known geometry)."""

    def __init__(self, intents: dict[int, np.ndarray]) -> None:
        self.intents = intents

    def intent(self, vehicle_id: int) -> np.ndarray | None:
        return self.intents.get(vehicle_id)


def test_a_conflict_a_plan_shows_turns_only_the_vehicle_whose_detour_stays_in_the_area() -> None:
    # As above, beside the area's west edge: vehicle 1 turning away (west) would leave the
    # area, so vehicle 2 gives way (east) and vehicle 1 holds its plan.
    area = Area(north_m=(0.0, 4000.0), east_m=(0.0, 4000.0))
    config = SearchConfig(area=area, vehicle_ids=(1, 2), seed=1, strategy="random")
    rng = np.random.default_rng(1)
    grid = ChromosomeGrid(area, config.bits_per_axis)
    coverage = Coverage(grid, config.scan_radius_m, config.taboo_radius_m)
    t_s = INTENT_STEP_S * np.arange(INTENT_SAMPLES)
    converging = np.stack(
        [1000.0 + SPEED_MPS * np.cos(0.5236) * t_s, 100.0 + SPEED_MPS * np.sin(0.5236) * t_s],
        axis=1,
    )
    strategy = SwarmSearch(
        config, grid, coverage, RandomSearch(area, coverage, rng), rng, migration=False,
        intents=ScriptedIntents({1: converging}),
    )  # fmt: skip
    for v, east_m in ((1, 100.0), (2, 450.0)):
        strategy.observe_reading(v, 0.0, 1000.0 - SPEED_MPS, east_m, 0.0)
    assert all(strategy.next_waypoints(v, 0.0, 2)[0].why == "search" for v in (1, 2))
    for v, east_m in ((1, 100.0), (2, 450.0)):
        strategy.observe_reading(v, 1.0, 1000.0, east_m, 0.0)
    # The probe runs once a second, on the first reading of the next second.
    strategy.observe_reading(2, 2.0, 1000.0 + SPEED_MPS, 450.0, 0.0)
    plans = {v: strategy.next_waypoints(v, 2.0, 2) for v in (1, 2)}
    assert [plans[v][0].why for v in (1, 2)] == ["search", "detour"]
    assert plans[2][0].east_m > 450.0 + CONFLICT_M and area.contains(
        plans[2][0].north_m, plans[2][0].east_m
    )
