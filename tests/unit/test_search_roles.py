"""Role allocation: team size and who joins the pinpointing team."""

from __future__ import annotations

from gcs.search.roles import HandoverDelay, choose_team, team_size


def test_three_of_four_pinpoint_and_one_keeps_searching() -> None:
    assert team_size(4, 3, search_open=True) == 3


def test_at_least_one_vehicle_keeps_searching_while_the_area_is_open() -> None:
    assert team_size(3, 3, search_open=True) == 2
    assert team_size(2, 3, search_open=True) == 1


def test_a_lone_vehicle_pinpoints_first() -> None:
    assert team_size(1, 3, search_open=True) == 1


def test_everyone_pinpoints_once_the_area_is_fully_searched() -> None:
    assert team_size(4, 3, search_open=False) == 4


def test_the_nearest_vehicles_join_the_team() -> None:
    positions = {1: (0.0, 0.0), 2: (900.0, 900.0), 3: (1000.0, 1100.0), 4: (950.0, 1000.0)}
    assert choose_team((), (1, 2, 3, 4), positions, (1000.0, 1000.0), 3) == (4, 3, 2)


def test_members_stay_and_the_nearest_other_fills_a_gap() -> None:
    positions = {1: (0.0, 0.0), 2: (100.0, 0.0), 3: (5000.0, 0.0), 4: (200.0, 0.0)}
    # Vehicle 3 is far but already in the team: it stays; 4 (nearest other) joins.
    assert choose_team((3, 1), (1, 2, 3, 4), positions, (0.0, 0.0), 3) == (3, 1, 2)


def test_the_farthest_member_leaves_a_team_too_large() -> None:
    positions = {1: (0.0, 0.0), 2: (100.0, 0.0), 3: (5000.0, 0.0)}
    assert choose_team((1, 2, 3), (1, 2, 3), positions, (0.0, 0.0), 2) == (1, 2)


def test_lost_members_drop_out_and_unknown_positions_come_last() -> None:
    positions = {1: (0.0, 0.0), 4: (10.0, 0.0)}
    assert choose_team((2, 1), (1, 3, 4, 5), positions, (0.0, 0.0), 3) == (1, 4, 3)


def test_a_silent_vehicle_is_handed_over_only_after_the_delay() -> None:
    delay = HandoverDelay(10.0)
    delay.silent(2, 100.0)
    delay.silent(2, 105.0)  # a repeat keeps the first time
    assert delay.due(109.9) == []
    assert delay.due(110.0) == [2]
    assert delay.due(200.0) == []
    delay.silent(3, 120.0)
    assert delay.heard(3) and not delay.heard(3)
    assert delay.due(200.0) == []
