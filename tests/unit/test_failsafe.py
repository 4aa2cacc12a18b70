"""The GCS link-loss failsafe as a pure state machine: heartbeats and times in, events out."""

from __future__ import annotations

import itertools
from typing import Any

from hypothesis import given
from hypothesis import strategies as st

from protocol.dialect_module import mavlink
from simfleet.failsafe import FailsafeAction, FailsafeCleared, FailsafeEntered, GcsFailsafe

m = mavlink


def heartbeat(mav_type: int = m.MAV_TYPE_GCS) -> Any:
    return m.MAVLink_heartbeat_message(mav_type, m.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


def wake(fs: GcsFailsafe, now_s: float) -> None:
    """What a node does: wake the service when its deadline has come."""
    deadline = fs.get_timer()
    if deadline is not None and deadline <= now_s:
        fs.handle_timer(now_s)


def texts(fs: GcsFailsafe) -> list[tuple[int, str]]:
    return [(msg.severity, msg.text) for msg in fs.take_messages()]


def test_a_vehicle_never_in_contact_never_fails_safe() -> None:
    fs = GcsFailsafe(timeout_s=5.0)
    # Heartbeats of vehicles and companions are no station.
    for t, kind in enumerate((m.MAV_TYPE_HELICOPTER, m.MAV_TYPE_ONBOARD_CONTROLLER)):
        fs.handle_message(heartbeat(kind), float(t))
    assert fs.get_timer() is None
    for t in (10.0, 100.0, 1e6):
        fs.handle_timer(t)
    assert not fs.active and fs.take_events() == [] and fs.take_messages() == []


def test_the_failsafe_starts_after_the_timeout_once_with_a_critical_text() -> None:
    fs = GcsFailsafe(timeout_s=5.0, action=FailsafeAction.ORBIT_HERE)
    fs.handle_message(heartbeat(), 10.0)
    assert fs.get_timer() == 15.0
    wake(fs, 14.9)
    assert not fs.active and fs.take_events() == []
    # A vehicle's heartbeat at 14 s does not keep the link up.
    fs.handle_message(heartbeat(m.MAV_TYPE_HELICOPTER), 14.0)
    wake(fs, 15.0)
    assert fs.active
    assert fs.take_events() == [FailsafeEntered(FailsafeAction.ORBIT_HERE, 10.0, 15.0)]
    assert texts(fs) == [(m.MAV_SEVERITY_CRITICAL, "GCS link lost: failsafe, orbiting here")]
    assert fs.get_timer() is None  # said once, not again every wake-up
    fs.handle_timer(30.0)
    assert fs.take_events() == [] and fs.take_messages() == []


def test_the_next_gcs_heartbeat_ends_it_with_a_notice_and_rearms_the_timeout() -> None:
    fs = GcsFailsafe(timeout_s=5.0, action=FailsafeAction.RETURN_TO_ENTRY)
    fs.handle_message(heartbeat(), 0.0)
    wake(fs, 5.0)
    fs.take_events(), fs.take_messages()
    fs.handle_message(heartbeat(), 42.0)
    assert not fs.active
    assert fs.take_events() == [FailsafeCleared(FailsafeAction.RETURN_TO_ENTRY, 42.0)]
    assert texts(fs) == [(m.MAV_SEVERITY_NOTICE, "GCS link regained: resuming mission")]
    assert fs.get_timer() == 47.0
    fs.handle_message(heartbeat(), 43.0)  # a heartbeat in contact says nothing
    assert fs.take_events() == [] and fs.take_messages() == []


def test_a_timeout_of_zero_disables_it_and_the_time_scale_stretches_it() -> None:
    fs = GcsFailsafe(timeout_s=0.0)
    fs.handle_message(heartbeat(), 0.0)
    assert fs.get_timer() is None
    fs.handle_timer(1e6)
    assert not fs.active
    # Over UDP at speedup 25 the station's 5 s are 125 s of the vehicle's clock.
    fs = GcsFailsafe(timeout_s=5.0, time_scale=25.0)
    fs.handle_message(heartbeat(), 100.0)
    assert fs.get_timer() == 225.0


@given(
    timeout_s=st.floats(0.5, 20.0),
    steps=st.lists(st.tuples(st.floats(0.01, 15.0), st.booleans()), max_size=60),
)
def test_in_failsafe_exactly_when_a_station_was_heard_and_not_for_the_timeout(
    timeout_s: float, steps: list[tuple[float, bool]]
) -> None:
    """The law: at any time the failsafe is on iff a GCS heartbeat came once and the last
    came ``timeout_s`` or more ago; entries and ends alternate, each with its text."""
    fs = GcsFailsafe(timeout_s=timeout_s)
    now_s, last_s = 0.0, None
    kinds: list[type] = []
    for gap_s, beat in steps:
        # The node wakes the service at its deadline, then the next input comes.
        deadline = fs.get_timer()
        if deadline is not None and deadline <= now_s + gap_s:
            fs.handle_timer(deadline)
        now_s += gap_s
        if beat:
            fs.handle_message(heartbeat(), now_s)
            last_s = now_s
        wake(fs, now_s)
        assert fs.active == (last_s is not None and now_s >= last_s + timeout_s)
        events = fs.take_events()
        assert len(fs.take_messages()) == len(events)
        kinds += [type(e) for e in events]
    assert all(a is not b for a, b in itertools.pairwise(kinds))
    assert kinds[:1] in ([], [FailsafeEntered])
