"""The `adaptive` search pattern: flyable legs, the ground they gain, teammates' plans."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from gcs.search.adaptive import (
    OVERDUE_S,
    PLAN_SEPARATION_M,
    SAMPLE_STEP_M,
    AdaptiveSearch,
    Leg,
    Pose,
    plan_leg,
)
from gcs.search.chromosome import ChromosomeGrid
from gcs.search.config import SearchConfig
from gcs.search.conflicts import INTENT_SAMPLES, INTENT_STEP_S
from gcs.search.coverage import Coverage
from gcs.search.entry import migration_point
from protocol.mission_file import Area

AREA = Area(north_m=(0.0, 4000.0), east_m=(0.0, 4000.0))
#: A strip one swath wide (W = 2 x 500 m), for hand computations.
STRIP = Area(north_m=(0.0, 4000.0), east_m=(0.0, 1000.0))
CONFIG = SearchConfig(area=AREA, vehicle_ids=(1, 2, 3, 4), strategy="adaptive")
#: The tightest turn the Puma flies at trim: 42.08 m/s at 0.07 rad/s.
TIGHTEST_M = 42.08 / 0.07
ACCEPTANCE_M = CONFIG.acceptance_radius_m


def search(config: SearchConfig = CONFIG, seed: int = 1) -> AdaptiveSearch:
    grid = ChromosomeGrid(config.area, config.bits_per_axis)
    coverage = Coverage(grid, config.scan_radius_m, config.taboo_radius_m)
    return AdaptiveSearch(config, coverage, np.random.default_rng(seed))


def place(pattern: AdaptiveSearch, vehicle_id: int, pose: Pose) -> None:
    """Two readings a second apart that put the vehicle at `pose`."""
    back_m = 42.08
    pattern.observe(
        vehicle_id,
        0.0,
        pose.north_m - back_m * math.cos(pose.heading_rad),
        pose.east_m - back_m * math.sin(pose.heading_rad),
    )
    pattern.observe(vehicle_id, 1.0, pose.north_m, pose.east_m)


def assert_flyable(start: Pose, samples: np.ndarray) -> None:
    """No turn tighter than the Puma's: between successive sample chords the direction
    turns by at most their mean length over the tightest radius, from the start heading on,
    and never reverses."""
    points = [np.array([start.north_m, start.east_m])]
    for p in samples:
        if np.linalg.norm(p - points[-1]) > 1e-6:
            points.append(p)
    headings = [start.heading_rad]
    lengths = [0.0]
    for a, b in itertools.pairwise(points):
        d = b - a
        headings.append(math.atan2(d[1], d[0]))
        lengths.append(float(np.linalg.norm(d)))
    # A chord's heading is only known to the rounding of its end points over its length:
    # a micrometre chord 5 km out has a heading good to about 1e-8 rad.
    rounding_m = 4.0 * np.finfo(float).eps * max(float(np.abs(points).max()), 1.0)
    for k in range(1, len(headings)):
        turn = abs(math.remainder(headings[k] - headings[k - 1], 2.0 * math.pi))
        allowed = 0.5 * (lengths[k - 1] + lengths[k]) / TIGHTEST_M
        noise = sum(rounding_m / length for length in lengths[k - 1 : k + 1] if length > 0.0)
        assert turn <= allowed + noise + 1e-12, (k, turn, allowed)


poses = st.builds(
    Pose,
    st.floats(-1000.0, 5000.0),
    st.floats(-1000.0, 5000.0),
    st.floats(-math.pi, math.pi),
)
points = st.tuples(st.floats(-1000.0, 5000.0), st.floats(-1000.0, 5000.0))


@settings(max_examples=300, deadline=None)
@given(start=poses, point=points)
# A point almost dead ahead: a micrometre turn whose chord heading is rounding noise.
@example(start=Pose(585.0, 1e-05, math.pi), point=(0.0, 0.0))
def test_every_leg_is_flyable_and_ends_heading_for_its_waypoint(
    start: Pose, point: tuple[float, float]
) -> None:
    radius_m = 1.2 * TIGHTEST_M
    leg = plan_leg(start, point, radius_m, ACCEPTANCE_M)
    # The guidance turns toward the side the point lies on; the circle it turns on.
    bearing = math.atan2(point[1] - start.east_m, point[0] - start.north_m)
    side = 1.0 if math.remainder(bearing - start.heading_rad, 2.0 * math.pi) >= 0.0 else -1.0
    centre = (
        start.north_m - side * radius_m * math.sin(start.heading_rad),
        start.east_m + side * radius_m * math.cos(start.heading_rad),
    )
    d = math.dist(centre, point)
    if leg is None:
        # Only a point the guidance cannot turn onto (inside the circle), or one it
        # would be within acceptance of before the turn ends, has no leg.
        assert d <= radius_m or d * d - radius_m * radius_m < ACCEPTANCE_M**2
        return
    assert d > radius_m
    assert_flyable(start, leg.samples)
    # It ends where the vehicle switches to the next waypoint, heading straight for it.
    end = (leg.end.north_m, leg.end.east_m)
    assert math.dist(end, point) == pytest.approx(ACCEPTANCE_M)
    towards = math.atan2(point[1] - end[1], point[0] - end[0])
    assert math.remainder(leg.end.heading_rad - towards, 2.0 * math.pi) == pytest.approx(
        0.0, abs=1e-9
    )
    assert np.allclose(leg.samples[-1], end)
    steps = np.linalg.norm(np.diff(leg.samples, axis=0), axis=1)
    assert steps.max() <= 100.0 + 1e-6


@settings(max_examples=40, deadline=None)
@given(start=poses, seed=st.integers(0, 2**16))
def test_plans_chain_into_one_flyable_path_from_any_pose(start: Pose, seed: int) -> None:
    pattern = search(seed=seed)
    place(pattern, 1, start)
    at = (start.north_m, start.east_m)
    for _ in range(4):
        point = pattern.next_point(1, *at)
        assert point is not None
        at = point
    legs: list[Leg] = pattern.legs(1)
    assert len(legs) == 4
    for before, after in itertools.pairwise(legs):
        assert after.start == before.end
    assert_flyable(legs[0].start, np.concatenate([leg.samples for leg in legs]))


def strip_search() -> AdaptiveSearch:
    return search(SearchConfig(area=STRIP, vehicle_ids=(1, 2), strategy="adaptive"))


# Straight up the middle of the strip from 1000 m south of it, to a waypoint 3200 m
# north of its edge: the leg ends 200 m short, at 3000 m, after 4000 m of flight.
NORTH = Pose(-1000.0, 500.0, 0.0)
WAYPOINT = (3200.0, 500.0)
SECONDS = 4000.0 / 42.08
DETECTION_M = 500.0


def test_a_straight_leg_over_open_ground_gains_its_swath_per_second() -> None:
    # Every target centre within the detection range (500 m) of the path is ruled out:
    # the strip's full width from 0 to 3000 m, and a half disc beyond the end.
    swath_m2 = 1000.0 * 3000.0 + 0.5 * math.pi * DETECTION_M**2
    rate = strip_search().new_area_per_second(NORTH, [WAYPOINT])
    assert rate == pytest.approx(swath_m2 / SECONDS, rel=0.03)


def test_ground_a_reading_has_cleared_is_not_gained_again() -> None:
    pattern = strip_search()
    for north_m in np.arange(0.0, 1500.0 + 1e-9, 25.0):
        pattern.observe(2, float(north_m), float(north_m), 500.0)
    # Readings up to 1500 m rule out the strip to 1500 m and the half disc beyond: what
    # the leg still gains is the strip from 1500 to 3000 m.
    rate = pattern.new_area_per_second(NORTH, [WAYPOINT])
    assert rate == pytest.approx(1000.0 * 1500.0 / SECONDS, rel=0.05)


def teammate_with_a_plan() -> tuple[AdaptiveSearch, AdaptiveSearch, Leg]:
    """A search in which vehicle 2 has planned from south of the area, the same search
    without that plan, and vehicle 2's first leg."""
    pattern = search()
    fresh = search()
    teammate = Pose(-300.0, 500.0, math.radians(45.0))
    place(pattern, 2, teammate)
    place(fresh, 2, teammate)
    assert pattern.next_point(2, teammate.north_m, teammate.east_m) is not None
    (leg,) = pattern.legs(2)
    return pattern, fresh, leg


def test_a_teammates_planned_leg_counts_as_searched_until_its_plan_is_dropped() -> None:
    pattern, fresh, leg = teammate_with_a_plan()
    point = leg.waypoint
    before = fresh.new_area_per_second(leg.start, [leg.waypoint])
    assert before > 0.5 * 2.0 * DETECTION_M * 42.08  # mostly new ground
    # Flying the teammate's leg again gains nothing, nor does most of any leg along it.
    assert pattern.new_area_per_second(leg.start, [leg.waypoint]) == 0.0
    pattern.release(2, [point], None)
    assert pattern.new_area_per_second(leg.start, [leg.waypoint]) == before


def test_the_next_vehicle_plans_beside_a_teammates_leg_not_over_it() -> None:
    pattern = search()
    for v in (1, 2):
        place(pattern, v, Pose(-300.0, -300.0 + 400.0 * v, math.radians(45.0)))
    first = pattern.next_point(1, -300.0, 100.0)
    second = pattern.next_point(2, -300.0, 500.0)
    assert first is not None and second is not None
    (leg_1,), (leg_2,) = pattern.legs(1), pattern.legs(2)
    alone = search()
    place(alone, 2, Pose(-300.0, 500.0, math.radians(45.0)))
    # Vehicle 2's leg gains at least two thirds of what it would alone.
    shared = search()
    place(shared, 2, Pose(-300.0, 500.0, math.radians(45.0)))
    for north_m, east_m in leg_1.samples:
        shared.observe(1, 0.0, float(north_m), float(east_m))
    assert shared.new_area_per_second(leg_2.start, [leg_2.waypoint]) >= (
        2.0 / 3.0 * alone.new_area_per_second(leg_2.start, [leg_2.waypoint])
    )


def first_reached_s(north_m: np.ndarray, east_m: np.ndarray) -> np.ndarray:
    """When the straight NORTH leg first comes within the detection range of a point, by
    hand: it flies up the line east = 500 m from north = -1000 m at 42.08 m/s."""
    off_m = np.abs(east_m - 500.0)
    along_m = north_m - np.sqrt(np.maximum(DETECTION_M**2 - off_m**2, 0.0))
    return np.where(off_m <= DETECTION_M, (np.maximum(along_m, -1000.0) + 1000.0) / 42.08, np.inf)


def test_a_straight_leg_saves_the_seconds_each_square_metre_is_searched_before_the_horizon() -> (
    None
):
    # Over open ground nothing else would search before the horizon H: every square metre
    # the leg reaches at t (before its end at 3000 m, and before H) is worth H - t.
    pattern = strip_search()
    horizon_s = pattern.horizon_s()
    step_m = 5.0
    north_m, east_m = np.meshgrid(
        np.arange(step_m / 2, 4000.0, step_m), np.arange(step_m / 2, 1000.0, step_m)
    )
    reached_s = first_reached_s(north_m, east_m)
    # The leg ends at 3000 m: beyond, only what is within range of its end is reached.
    end_m = 3000.0
    reached_s[(north_m > end_m) & (np.hypot(north_m - end_m, east_m - 500.0) > DETECTION_M)] = (
        np.inf
    )
    expected = float(np.sum(np.maximum(horizon_s - reached_s, 0.0))) * step_m**2
    saved = pattern.seconds_saved(1, NORTH, 0.0, [WAYPOINT])
    assert saved == pytest.approx(expected, rel=0.03)


def test_a_teammates_plan_counts_as_searched_at_the_time_it_is_planned_to_be() -> None:
    pattern, fresh, leg = teammate_with_a_plan()
    plan = pattern.plan(2)
    assert plan is not None
    path = [leg.waypoint, *map(tuple, plan)]
    alone = fresh.seconds_saved(1, leg.start, leg.start_s, path)
    assert alone > 0.0
    # The teammate's own path flown at the same time saves nothing (but for the chords'
    # few centimetres short of the arcs); flown 10 s sooner it saves 10 s on (nearly)
    # every square metre it searches before the horizon.
    assert pattern.seconds_saved(1, leg.start, leg.start_s, path) <= 1e-3 * alone
    sooner = pattern.seconds_saved(1, leg.start, leg.start_s - 10.0, path)
    searched_m2 = fresh.seconds_saved(1, leg.start, leg.start_s - 1.0, path) - alone
    assert sooner == pytest.approx(10.0 * searched_m2, rel=0.05)
    pattern.release(2, [leg.waypoint], None)
    assert pattern.seconds_saved(1, leg.start, leg.start_s, path) == alone


def teammate_leg() -> tuple[AdaptiveSearch, Pose, Leg]:
    """A pattern in which vehicle 2, entering from below the area, has one leg issued."""
    pattern = search()
    teammate = Pose(-300.0, 500.0, math.radians(45.0))
    place(pattern, 2, teammate)
    assert pattern.next_point(2, teammate.north_m, teammate.east_m) is not None
    (leg,) = pattern.legs(2)
    return pattern, teammate, leg


def test_a_path_meeting_a_teammates_plan_head_on_is_a_conflict_and_one_far_off_is_not() -> None:
    pattern, teammate, leg = teammate_leg()
    # Vehicle 1 flies the teammate's first leg backwards, from its far end, at the time
    # the teammate starts it: they meet head on halfway, in the probe's look-ahead.
    back = Pose(leg.end.north_m, leg.end.east_m, leg.end.heading_rad + math.pi)
    towards = (teammate.north_m, teammate.east_m)
    assert pattern.conflicts(1, back, leg.start_s, [towards]) > 0
    # The same path 3 km off to the side at the same time comes nowhere near.
    aside = Pose(back.north_m, back.east_m + 3000.0, back.heading_rad)
    assert pattern.conflicts(1, aside, leg.start_s, [(towards[0], towards[1] + 3000.0)]) == 0


def test_a_path_alongside_a_teammates_plan_nearer_than_the_separation_is_a_conflict() -> None:
    pattern, _, leg = teammate_leg()
    # Vehicle 1 flies the teammate's leg beside it, at the same time and speed: parallel
    # tracks never close, so only the planned separation says they are too near.
    across = leg.start.heading_rad + 0.5 * math.pi
    for offset_m, near in ((PLAN_SEPARATION_M - 100.0, True), (PLAN_SEPARATION_M + 100.0, False)):
        shift = np.array([math.cos(across), math.sin(across)]) * offset_m
        start = Pose(
            leg.start.north_m + shift[0], leg.start.east_m + shift[1], leg.start.heading_rad
        )
        aside = (leg.waypoint[0] + shift[0], leg.waypoint[1] + shift[1])
        count = pattern.conflicts(1, start, leg.start_s, [aside])
        assert (count > 0) == near, (offset_m, count)


def test_a_vehicle_off_its_leg_has_the_leg_planned_again_from_where_it_is() -> None:
    pattern = search()
    start = Pose(500.0, 500.0, 0.0)
    place(pattern, 1, start)
    waypoint = pattern.next_point(1, start.north_m, start.east_m)
    assert waypoint is not None
    # A reading 400 m east of where the leg starts (a detour took it there): the leg is
    # the path from there, on the heading from the last reading, to the same waypoint.
    pattern.observe(1, 2.0, 520.0, 900.0)
    (followed,) = pattern.legs(1)
    assert followed.waypoint == waypoint
    assert (followed.start.north_m, followed.start.east_m) == (520.0, 900.0)
    assert followed.start.heading_rad == pytest.approx(math.atan2(400.0, 20.0))
    assert followed.start_s == 2.0
    expected = plan_leg(followed.start, waypoint, pattern.turn_radius_m, ACCEPTANCE_M)
    assert expected is not None
    np.testing.assert_allclose(followed.samples, expected.samples)
    # Readings on the leg leave it as it is.
    on_path = followed.samples[3]
    pattern.observe(1, 4.0, float(on_path[0]), float(on_path[1]))
    assert pattern.legs(1)[0] is followed


def test_the_intent_runs_along_the_planned_path_at_cruise_speed_from_where_the_vehicle_is() -> None:
    pattern = search()
    start = Pose(500.0, 500.0, math.radians(45.0))
    place(pattern, 1, start)
    assert pattern.intent(1) is None  # nothing planned yet
    assert pattern.next_point(1, start.north_m, start.east_m) is not None
    (leg,) = pattern.legs(1)
    here = leg.samples[2] + (30.0, -30.0)  # a little off the path, within the tolerance
    pattern.observe(1, 2.0, float(here[0]), float(here[1]))
    intent = pattern.intent(1)
    assert intent is not None and intent.shape == (INTENT_SAMPLES, 2)
    np.testing.assert_allclose(intent[0], here)
    steps_m = np.hypot(*np.diff(intent, axis=0).T)
    speed_m = CONFIG.speed_mps * INTENT_STEP_S
    # Chords of arcs are a little shorter than the arcs; the first step joins the path.
    assert np.all(steps_m[1:] <= speed_m + 1e-6) and np.all(steps_m[1:] > 0.97 * speed_m)
    # The points flown on the leg lie on its path (between its samples).
    on_leg = [np.min(np.hypot(*(leg.samples - p).T)) for p in intent[1:]]
    assert max(on_leg[: int(0.5 * leg.length_m / speed_m)]) <= SAMPLE_STEP_M


def test_a_leg_no_one_flies_is_dropped_when_first_due_though_followed_meanwhile() -> None:
    pattern = search()
    start = Pose(500.0, 500.0, 0.0)
    place(pattern, 1, start)
    assert pattern.next_point(1, start.north_m, start.east_m) is not None
    (leg,) = pattern.legs(1)
    assert leg.due_s == pytest.approx(leg.end_s(CONFIG.speed_mps) + OVERDUE_S)
    # The vehicle flies east, away from the leg (its waypoint dropped by the core): each
    # second the leg is planned again from where it is, but keeps its first due time.
    t_s, east_m = 2.0, 500.0
    while t_s < leg.due_s:
        east_m += CONFIG.speed_mps
        pattern.observe(1, t_s, 500.0, east_m)
        assert [followed.due_s for followed in pattern.legs(1)] == [leg.due_s]
        t_s += 1.0
    pattern.observe(1, t_s, 500.0, east_m + CONFIG.speed_mps)
    assert pattern.legs(1) == []


def test_building_the_pattern_compiles_its_planning_kernels_before_any_plan() -> None:
    # In a process of its own: this one may have called the kernels already. A first run
    # that compiled them at its first plan stalled a station flying over UDP.
    script = """
import json
import numpy as np
from gcs.search import adaptive
from gcs.search.chromosome import ChromosomeGrid
from gcs.search.config import SearchConfig
from gcs.search.coverage import Coverage
from protocol.mission_file import Area
kernels = (adaptive._population_gain, adaptive.visit_cells)
before = [len(k.signatures) for k in kernels]
config = SearchConfig(
    area=Area((0.0, 4000.0), (0.0, 4000.0)), vehicle_ids=(1, 2), strategy="adaptive"
)
grid = ChromosomeGrid(config.area, config.bits_per_axis)
coverage = Coverage(grid, config.scan_radius_m, config.taboo_radius_m)
adaptive.AdaptiveSearch(config, coverage, np.random.default_rng(1))
print(json.dumps({"before": before, "after": [len(k.signatures) for k in kernels]}))
"""
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True
    )
    counts = json.loads(done.stdout)
    assert counts["before"] == [0, 0]
    assert min(counts["after"]) >= 1, counts


#: The paper's swarm: four vehicles 400 m apart east of the entry at (-300, -300) m.
PAPER_STARTS = tuple((v, -300.0, -300.0 + 400.0 * (v - 1)) for v in (1, 2, 3, 4))


def counted_coevolutions(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Each coevolution run from now on (by any AdaptiveSearch) appends its group size."""
    calls: list[int] = []
    coevolve = AdaptiveSearch._coevolve

    def counted(self: AdaptiveSearch, starts: dict[int, Pose]) -> None:
        calls.append(len(starts))
        coevolve(self, starts)

    monkeypatch.setattr(AdaptiveSearch, "_coevolve", counted)
    return calls


def test_the_start_plans_are_worked_out_when_the_pattern_is_built_and_flown_from_there(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    calls = counted_coevolutions(monkeypatch)
    pattern = search(replace(CONFIG, starts_ne=PAPER_STARTS))
    assert calls == [4]
    for v, north_m, east_m in PAPER_STARTS:
        pattern.observe(v, 0.0, north_m, east_m)
    point = migration_point(AREA, CONFIG.vehicle_ids, ACCEPTANCE_M, 2, PAPER_STARTS[1][1:])
    waypoint = pattern.next_point(2, *point)
    assert calls == [4]  # no coevolution with the fleet flying
    assert waypoint is not None and AREA.contains(*waypoint)
    for v in CONFIG.vehicle_ids:
        assert pattern.plan(v) is not None


def test_a_fleet_elsewhere_than_the_mission_starts_is_planned_where_it_is(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    calls = counted_coevolutions(monkeypatch)
    pattern = search(replace(CONFIG, starts_ne=PAPER_STARTS))
    for v in CONFIG.vehicle_ids:
        pattern.observe(v, 0.0, 2000.0, 800.0 * v)
    assert pattern.next_point(1, 2000.0, 800.0) is not None
    assert calls == [4, 4]


def test_working_the_start_plans_out_searches_and_plans_no_ground() -> None:
    rehearsed, plain = search(replace(CONFIG, starts_ne=PAPER_STARTS)), search()
    start, path = Pose(0.0, 0.0, math.radians(45.0)), [(3000.0, 3000.0)]
    assert rehearsed.new_area_per_second(start, path) == plain.new_area_per_second(start, path)
    assert not rehearsed.exhausted() and rehearsed.plan(1) is None


#: An 8 km x 1 km strip with one vehicle inside each end: the south half is vehicle 1's
#: territory, the north half vehicle 2's (the starts are symmetric about the middle).
LONG = Area(north_m=(0.0, 8000.0), east_m=(0.0, 1000.0))
ENDS = ((1, 200.0, 500.0), (2, 7800.0, 500.0))


def test_a_teammates_territory_is_worth_the_seconds_by_which_a_vehicle_beats_its_owner_there() -> (
    None
):
    config = SearchConfig(area=LONG, vehicle_ids=(1, 2), strategy="adaptive", starts_ne=ENDS)
    pattern = search(config)
    for v, north_m, east_m in ENDS:
        pattern.observe(v, 0.0, north_m, east_m)
    horizon_s = pattern.horizon_s()
    # Vehicle 1 flies the whole strip north, the leg ending 200 m short of 7500 m.
    start, waypoint, end_m = Pose(200.0, 500.0, 0.0), (7500.0, 500.0), 7300.0
    step_m = 5.0
    north_m, east_m = np.meshgrid(
        np.arange(step_m / 2, 8000.0, step_m), np.arange(step_m / 2, 1000.0, step_m)
    )
    off_m = np.abs(east_m - 500.0)
    along_m = np.maximum(north_m - np.sqrt(DETECTION_M**2 - off_m**2), 200.0)
    reached_s = (along_m - 200.0) / 42.08
    beyond = (north_m > end_m) & (np.hypot(north_m - end_m, east_m - 500.0) > DETECTION_M)
    reached_s[beyond] = np.inf
    # The readings at the starts have cleared the ground around them.
    cleared = np.zeros_like(reached_s, dtype=bool)
    for _, n, e in ENDS:
        cleared |= np.hypot(north_m - n, east_m - e) <= DETECTION_M
    # Vehicle 2 could be at a point of its own open ground when it has flown straight there.
    owners_s = np.where(
        north_m > 4000.0, np.hypot(north_m - 7800.0, east_m - 500.0) / 42.08, np.inf
    )

    def saved(planned_s: np.ndarray) -> float:
        planned_s = np.where(cleared, 0.0, planned_s)
        return float(np.sum(np.maximum(np.minimum(planned_s, horizon_s) - reached_s, 0.0)))

    area_m2 = step_m**2
    claimed = pattern.seconds_saved(1, start, 0.0, [waypoint])
    assert claimed == pytest.approx(saved(owners_s) * area_m2, rel=0.03)
    # A teammate no longer searching (a pinpointer, a vehicle lost) claims nothing.
    pattern.release(2, [], None)
    assert pattern.seconds_saved(1, start, 0.0, [waypoint]) == pytest.approx(
        saved(np.full_like(reached_s, np.inf)) * area_m2, rel=0.03
    )
    assert claimed < 0.8 * pattern.seconds_saved(1, start, 0.0, [waypoint])
