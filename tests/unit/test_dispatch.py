"""The dispatcher keeps each vehicle's newest plan uploaded and never loses one."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from gcs.dispatch import Dispatcher

ALL = range(1, 10)


@dataclass(frozen=True, eq=False)
class Point:
    north_m: float
    east_m: float = 0.0
    acceptance_radius_m: float = 200.0


def test_first_plan_is_uploaded_once_and_held_after_the_ack() -> None:
    d = Dispatcher()
    a, b = Point(1), Point(2)
    d.want(1, (a, b))
    (upload,) = d.take_uploads(0.0, ALL)
    assert upload.waypoints == (a, b)
    d.want(1, (a, b))  # the same plan again is not a new upload
    assert d.take_uploads(0.1, ALL) == []
    d.upload_done(1, ok=True, now_s=0.2)
    assert d.held(1) == (a, b)
    assert d.waypoints_sent(1) == 2


def test_one_upload_in_flight_per_vehicle_and_the_newest_waiting_plan_wins() -> None:
    d = Dispatcher()
    a, b, c = Point(1), Point(2), Point(3)
    d.want(1, (a,))
    d.take_uploads(0.0, ALL)
    d.want(1, (b,))
    d.want(1, (c,))
    assert d.take_uploads(0.1, ALL) == []
    d.upload_done(1, ok=True, now_s=0.2)
    (upload,) = d.take_uploads(0.3, ALL)
    assert upload.waypoints == (c,)


def test_reached_items_name_the_point_and_are_never_sent_again() -> None:
    d = Dispatcher()
    a, b, c = Point(1), Point(2), Point(3)
    d.want(1, (a, b))
    d.take_uploads(0.0, ALL)
    d.upload_done(1, ok=True, now_s=0.0)
    assert d.reached(1, 0) is a
    assert d.held(1) == (b,)
    d.want(1, (a, b, c))  # a strategy that has not noticed yet
    (upload,) = d.take_uploads(1.0, ALL)
    assert upload.waypoints == (b, c)
    assert d.reached(1, 7) is None


def test_items_reached_during_a_transfer_are_dropped_from_the_new_mission() -> None:
    d = Dispatcher()
    a, b, c = Point(1), Point(2), Point(3)
    d.want(1, (a, b))
    d.take_uploads(0.0, ALL)
    d.upload_done(1, ok=True, now_s=0.0)
    d.want(1, (b, c))
    d.take_uploads(0.0, ALL)
    assert d.reached(1, 1) is b  # item 1 of the mission the vehicle still holds
    d.upload_done(1, ok=True, now_s=1.0)
    assert d.held(1) == (c,)
    (upload,) = d.take_uploads(1.0, ALL)
    assert upload.waypoints == (c,)


def test_failed_upload_is_retried_after_the_delay() -> None:
    d = Dispatcher(retry_after_s=1.0)
    a, b = Point(1), Point(2)
    d.want(1, (a, b))
    d.take_uploads(0.0, ALL)
    d.upload_done(1, ok=False, now_s=0.5)
    assert d.failures(1) == 1
    assert d.take_uploads(1.0, ALL) == []
    (retry,) = d.take_uploads(1.5, ALL)
    assert retry.waypoints == (a, b)


def test_vehicles_are_independent() -> None:
    d = Dispatcher()
    d.want(1, (Point(1),))
    d.want(2, (Point(2),))
    assert sorted(u.system_id for u in d.take_uploads(0.0, ALL)) == [1, 2]


def test_a_lost_vehicles_plan_waits_until_it_is_reachable_again() -> None:
    d = Dispatcher()
    d.want(4, (Point(1),))
    assert d.take_uploads(0.0, reachable={1, 2, 3}) == []
    (upload,) = d.take_uploads(1.0, reachable={1, 2, 3, 4})
    assert upload.system_id == 4


def test_sent_points_are_the_accepted_ones_once_each_in_order() -> None:
    d = Dispatcher()
    a, b, c = Point(1), Point(2), Point(3)
    d.want(1, (a, b))
    d.take_uploads(0.0, ALL)
    d.upload_done(1, ok=True, now_s=0.0)
    d.want(1, (b, c))
    d.take_uploads(1.0, ALL)
    d.upload_done(1, ok=False, now_s=1.0)  # refused: c not delivered yet
    assert d.sent_points(1) == [a, b]
    d.take_uploads(3.0, ALL)
    d.upload_done(1, ok=True, now_s=3.0)
    assert d.sent_points(1) == [a, b, c]


def test_a_rebooted_vehicle_is_sent_its_plan_again() -> None:
    d = Dispatcher()
    a, b = Point(1), Point(2)
    d.want(1, (a, b))
    d.take_uploads(0.0, ALL)
    d.upload_done(1, ok=True, now_s=0.1)
    assert d.take_uploads(0.2, ALL) == []
    d.vehicle_rebooted(1)
    # Items it reports now index no mission it holds.
    assert d.reached(1, 0) is None
    (upload,) = d.take_uploads(0.3, ALL)
    assert upload.waypoints == (a, b)


def held_plan(d: Dispatcher, *points: Point) -> None:
    d.want(1, points)
    d.take_uploads(0.0, ALL)
    d.upload_done(1, ok=True, now_s=0.0)


def test_the_watchdog_gives_up_on_a_waypoint_the_vehicle_comes_no_nearer_to() -> None:
    d = Dispatcher()
    a, b = Point(5000.0), Point(9000.0)
    held_plan(d, a, b)
    # Circling 1000 m from the point: no progress for 120 s of the vehicle's clock.
    for t in range(0, 120, 5):
        angle = t / 10.0
        north, east = 5000.0 + 1000.0 * math.cos(angle), 1000.0 * math.sin(angle)
        assert d.watch(1, north, east, alerted=False, time_s=float(t)) is None
    point, record = d.watch(1, 4000.0, 0.0, alerted=False, time_s=120.0)
    assert point is a and record.reason == "no progress"
    assert record.closest_m == pytest.approx(1000.0, abs=1.0) and record.stalled_s == 120.0
    # The point counts as passed: the vehicle is watched on its next one.
    assert d.held(1) == (b,)
    assert d.watch(1, 4000.0, 0.0, alerted=False, time_s=121.0) is None


def test_the_watchdog_leaves_a_vehicle_alone_while_it_closes_in() -> None:
    d = Dispatcher()
    a = Point(20_000.0)
    held_plan(d, a)
    for t in range(0, 400):
        # 42 m/s straight at it, with a 45 s U-turn-like stall at the start.
        north = 0.0 if t < 45 else 42.0 * (t - 45)
        assert d.watch(1, north, 0.0, alerted=False, time_s=float(t)) is None


def test_avoidance_alerts_near_the_point_give_up_sooner() -> None:
    d = Dispatcher()
    a = Point(1000.0)
    held_plan(d, a)
    assert d.watch(1, 0.0, 0.0, alerted=False, time_s=0.0) is None
    assert d.watch(1, 600.0, 0.0, alerted=True, time_s=10.0) is None
    assert d.watch(1, 600.0, 100.0, alerted=False, time_s=69.0) is None
    point, record = d.watch(1, 620.0, 0.0, alerted=False, time_s=70.0)
    assert point is a and record.reason == "avoidance alerts near it"


def test_an_adopted_mission_is_held_from_its_current_item_and_topped_up_by_upload() -> None:
    # A restarted station reads the vehicle's mission back: the points before the
    # current item are behind it, item numbers index the adopted mission.
    d = Dispatcher()
    a, b, c = Point(1), Point(2), Point(3)
    d.adopt(1, (a, b), current_seq=1)
    assert d.held(1) == (b,)
    d.want(1, (b,))  # what it holds already: nothing to send
    assert d.take_uploads(0.0, ALL) == []
    assert d.reached(1, 1) is b
    d.want(1, (c,))
    (upload,) = d.take_uploads(0.1, ALL)
    assert upload.waypoints == (c,)
