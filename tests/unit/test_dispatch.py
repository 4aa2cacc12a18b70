"""The dispatcher keeps a look-ahead on every vehicle and never loses a plan."""

from __future__ import annotations

from dataclasses import dataclass

from gcs.dispatch import Dispatcher


@dataclass(frozen=True, eq=False)
class Point:
    north_m: float
    east_m: float = 0.0
    acceptance_radius_m: float = 200.0


def test_first_plan_is_uploaded_once_and_held_after_the_ack() -> None:
    d = Dispatcher(lookahead=2)
    a, b = Point(1), Point(2)
    d.replace(1, (a, b))
    (upload,) = d.take_uploads(0.0)
    assert upload.waypoints == (a, b)
    assert d.take_uploads(0.1) == []  # one upload in flight per vehicle
    d.upload_done(1, ok=True, now_s=0.2)
    assert d.held(1) == (a, b)
    assert d.waypoints_sent(1) == 2
    assert d.shortfall(1) == 0


def test_reaching_an_item_resends_the_rest_topped_up_to_the_lookahead() -> None:
    d = Dispatcher(lookahead=2)
    a, b, c = Point(1), Point(2), Point(3)
    d.replace(1, (a, b))
    d.take_uploads(0.0)
    d.upload_done(1, ok=True, now_s=0.0)
    d.reached(1, 0)
    assert d.shortfall(1) == 1
    d.extend(1, (c,))
    (upload,) = d.take_uploads(1.0)
    assert upload.waypoints == (b, c)


def test_items_reached_during_a_transfer_are_not_flown_again() -> None:
    d = Dispatcher(lookahead=2)
    a, b, c = Point(1), Point(2), Point(3)
    d.replace(1, (a, b))
    d.take_uploads(0.0)
    d.upload_done(1, ok=True, now_s=0.0)
    d.replace(1, (b, c))  # e.g. a top-up sent before the vehicle got to b
    d.take_uploads(0.0)
    d.reached(1, 1)  # item 1 of the *old* mission: b
    d.upload_done(1, ok=True, now_s=1.0)
    assert d.held(1) == (c,)
    (upload,) = d.take_uploads(1.0)
    assert upload.waypoints == (c,)


def test_failed_upload_is_retried_after_the_delay_and_newer_plans_win() -> None:
    d = Dispatcher(lookahead=2, retry_after_s=1.0)
    a, b, c = Point(1), Point(2), Point(3)
    d.replace(1, (a, b))
    d.take_uploads(0.0)
    d.upload_done(1, ok=False, now_s=0.5)
    assert d.failures(1) == 1
    assert d.take_uploads(1.0) == []
    (retry,) = d.take_uploads(1.5)
    assert retry.waypoints == (a, b)
    d.replace(1, (c,))
    d.upload_done(1, ok=False, now_s=2.0)
    (newest,) = d.take_uploads(3.0)
    assert newest.waypoints == (c,)


def test_vehicles_are_independent() -> None:
    d = Dispatcher()
    d.replace(1, (Point(1),))
    d.replace(2, (Point(2),))
    assert sorted(u.system_id for u in d.take_uploads(0.0)) == [1, 2]
