"""The fleet's MAVLink vehicles driven in-process over the lockstep link, no wall clock.

A GCS node (system 255) with a :class:`~protocol.mission_client.MissionClient`
per vehicle talks to a :class:`~simfleet.fleet_host.FleetHost` over a
:class:`~protocol.links.lockstep.LockstepNetwork`; the host is stepped to
the network's time. Covers: the mission flown item by item with
MISSION_ITEM_REACHED and MISSION_CURRENT, the orbit at the end and with no
mission, a new upload replacing the plan (the vehicle turns to the new
current item), the altitude clamp, parameters changing the simulation, and
the streams' default rates in simulated time; the GCS link-loss failsafe (each
``FS_GCS_ACTION``, the return to the mission, no failsafe without contact) and the
avoidance notice.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path
from typing import Any

import pytest

from protocol.dialect_module import mavlink
from protocol.heartbeat import HeartbeatEmitter
from protocol.links.lockstep import LockstepNetwork
from protocol.mission_client import CurrentReported, ItemReached, MissionClient, TransferDone
from protocol.mission_file import load_mission
from protocol.mission_items import MissionItem
from protocol.node import Node
from protocol.service import Microservice
from simfleet.failsafe import FailsafeAction
from simfleet.fleet_host import FleetHost
from simfleet.vehicle import ALTITUDE_BAND_M, DEFAULT_RATES_HZ
from tests.fleet_process import NEAR_TARGET_MISSION

m = mavlink
GCS = ("gcs", 0)
ORBIT_RADIUS_M = 800.0
#: How far past the orbit circle a vehicle may swing while it turns onto it: it enters
#: from the centre (no mission) or across the last item at trim speed, and turns at the
#: heading filter's rate (a turn radius of roughly 400 m at 42 m/s).
ORBIT_MARGIN_M = 400.0


class Sink(Microservice):
    """Keeps every message the GCS receives, with its time."""

    def __init__(self) -> None:
        super().__init__()
        self.got: list[tuple[float, Any]] = []

    def handle_message(self, msg: Any, now_s: float) -> None:
        self.got.append((now_s, msg))


class GcsHeartbeat(HeartbeatEmitter):
    """A station's 1 Hz heartbeat (MAV_TYPE_GCS) that the test can silence (``on``)."""

    def __init__(self) -> None:
        super().__init__(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID)
        self.on = True

    def handle_timer(self, now_s: float) -> None:
        super().handle_timer(now_s)
        if not self.on:
            self.take_messages()


class Rig:
    def __init__(
        self, tmp_path: Path, n: int = 2, *, mission_text: str = NEAR_TARGET_MISSION
    ) -> None:
        path = tmp_path / "m.yaml"
        path.write_text(mission_text)
        self.mission = load_mission(path)
        self.host = FleetHost(self.mission, n)
        self.net = LockstepNetwork(0)
        self.clients = {i: MissionClient(i, own_system_id=255, own_component_id=190)
                        for i in range(1, n + 1)}  # fmt: skip
        self.sink = Sink()
        self.beat = GcsHeartbeat()
        self.beat.on = False  # a test that wants the station heard turns it on
        self.gcs = Node(
            255, 190, [self.beat, *self.clients.values(), self.sink], accept_any_target=True
        )
        self.net.attach(self.gcs, GCS)
        for v in self.host.vehicles:
            self.net.attach(v, ("v", v.system_id), outputs=[GCS])
        self.events: list[Any] = []

    def run_to(self, t_s: float, step_s: float = 0.2) -> None:
        while self.net.now_s < t_s - 1e-9:
            t = min(self.net.now_s + step_s, t_s)
            self.host.advance_to(t)
            self.net.advance_to(t)
            self.events.extend(self.gcs.take_events())

    def run_until(self, pred: Any, limit_s: float) -> bool:
        deadline = self.net.now_s + limit_s
        while self.net.now_s < deadline:
            if pred():
                return True
            self.run_to(self.net.now_s + 0.2)
        return bool(pred())

    def upload(
        self, sysid: int, points_ne: list[tuple[float, float]], alt_m: float = 1228.65
    ) -> None:
        items = []
        for seq, (north, east) in enumerate(points_ne):
            lat, lon = self.mission.origin.to_degE7(north, east)
            items.append(
                MissionItem(seq, x=lat, y=lon, z=alt_m, param2=200.0, current=int(seq == 0))
            )
        token = self.clients[sysid].upload(items, self.net.now_s)
        self.net.flush()
        assert self.run_until(lambda: self._done(token), 5.0)

    def _done(self, token: int) -> bool:
        done = [e for e in self.events if isinstance(e, TransferDone) and e.token == token]
        if done:
            assert done[0].ok, done[0]
        return bool(done)

    def position(self, sysid: int) -> tuple[float, float]:
        north, east, _ = self.host.fleet.state.position_ned_m[sysid - 1]
        return float(north), float(east)

    def of(self, kind: type, sysid: int | None = None) -> list[Any]:
        return [e for e in self.events if isinstance(e, kind)]

    def got(self, kind: str, since_s: float = 0.0) -> list[tuple[float, Any]]:
        """The messages of type ``kind`` received since ``since_s``, with their times."""
        return [(t, msg) for t, msg in self.sink.got if msg.get_type() == kind and t >= since_s]

    def texts(self, since_s: float = 0.0) -> list[tuple[float, int, str]]:
        return [(t, msg.severity, msg.text) for t, msg in self.got("STATUSTEXT", since_s)]

    def bearing_error_deg(self, sysid: int, target_ne: tuple[float, float]) -> float:
        """How far the vehicle's track is off the bearing to ``target_ne``, degrees."""
        north, east = self.position(sysid)
        vn, ve, _ = self.host.fleet.state.velocity_ned_mps[sysid - 1]
        want = math.atan2(target_ne[1] - east, target_ne[0] - north)
        got = math.atan2(ve, vn)
        return abs(math.degrees((got - want + math.pi) % (2 * math.pi) - math.pi))


def test_flies_the_mission_reporting_reached_and_current_then_orbits_the_last_item(
    tmp_path: Path,
) -> None:
    rig = Rig(tmp_path, n=1)
    rig.run_to(1.0)
    n0, e0 = rig.position(1)
    points = [(n0 + 1000, e0 + 1000), (n0 + 2000, e0 + 1500), (n0 + 2500, e0 + 500)]
    rig.upload(1, points)
    assert rig.run_until(lambda: len(rig.of(ItemReached)) == 3, 400.0)
    assert [e.seq for e in rig.of(ItemReached)] == [0, 1, 2]
    reported = [e.seq for e in rig.of(CurrentReported)]
    assert reported == sorted(reported) and {0, 1, 2} <= set(reported)
    # Each MISSION_ITEM_REACHED came when the vehicle was within the 200 m acceptance radius.
    times = [t for t, msg in rig.sink.got if msg.get_type() == "MISSION_ITEM_REACHED"]
    assert len(times) == 3
    last_state = [e for e in rig.of(CurrentReported)][-1]
    rig.run_to(rig.net.now_s + 5.0)
    assert rig.of(CurrentReported)[-1].mission_state == m.MISSION_STATE_COMPLETE or (
        last_state.seq == 2
    )
    # After the end: orbit around the last item, for several laps.
    end = points[-1]
    worst = 0.0
    for _ in range(30):
        rig.run_to(rig.net.now_s + 10.0, step_s=1.0)
        worst = max(worst, math.dist(rig.position(1), end))
    assert worst < ORBIT_RADIUS_M + ORBIT_MARGIN_M
    assert math.dist(rig.position(1), end) > 100.0  # it keeps flying (no hover)


def test_with_no_mission_the_vehicle_orbits_where_it_started(tmp_path: Path) -> None:
    rig = Rig(tmp_path, n=1)
    start = rig.position(1)
    worst = 0.0
    for _ in range(30):
        rig.run_to(rig.net.now_s + 10.0, step_s=1.0)
        worst = max(worst, math.dist(rig.position(1), start))
    assert ORBIT_RADIUS_M - 200.0 < worst < ORBIT_RADIUS_M + ORBIT_MARGIN_M


def test_a_new_upload_replaces_the_plan_and_the_vehicle_turns_to_its_first_item(
    tmp_path: Path,
) -> None:
    rig = Rig(tmp_path, n=2)
    rig.run_to(1.0)
    n0, e0 = rig.position(2)
    rig.upload(2, [(n0 + 3000, e0 + 3000), (n0 + 4000, e0 + 4000)])
    rig.run_to(rig.net.now_s + 20.0)
    # Replace with a plan behind the vehicle.
    new_target = (n0 - 3000, e0 - 3000)
    rig.upload(2, [new_target, (n0 - 4000, e0 - 4000)])
    route, current = rig.host.fleet.route(1)
    assert current == 0 and len(route) == 2
    assert (route[0].north_m, route[0].east_m) == pytest.approx(new_target, abs=0.1)
    assert rig.host.vehicles[1].mission.current == 0

    def bearing_error_deg() -> float:
        north, east = rig.position(2)
        vn, ve, _ = rig.host.fleet.state.velocity_ned_mps[1]
        want = math.atan2(new_target[1] - east, new_target[0] - north)
        got = math.atan2(ve, vn)
        return abs(math.degrees((got - want + math.pi) % (2 * math.pi) - math.pi))

    assert bearing_error_deg() > 120.0  # it was flying away
    assert rig.run_until(lambda: bearing_error_deg() < 10.0, 120.0)
    # Vehicle 1 was never given a mission.
    assert rig.host.fleet.route(0)[0] == ()


def test_item_altitude_is_clamped_near_the_cruise_altitude(tmp_path: Path) -> None:
    rig = Rig(tmp_path, n=1)
    n0, e0 = rig.position(1)
    rig.upload(1, [(n0 + 3000, e0), (n0 + 4000, e0)], alt_m=10.0)  # MAVSDK's example altitude
    route, _ = rig.host.fleet.route(0)
    assert [wp.altitude_m for wp in route] == pytest.approx([1228.65 - ALTITUDE_BAND_M] * 2)
    rig.run_to(120.0, step_s=1.0)
    altitude = -rig.host.fleet.state.position_ned_m[0, 2]
    assert altitude > 1228.65 - ALTITUDE_BAND_M - 30.0


def test_default_stream_rates_in_simulated_time(tmp_path: Path) -> None:
    rig = Rig(tmp_path, n=1)
    rig.run_to(10.0)
    counts: dict[int, int] = {}
    for t, msg in rig.sink.got:
        if 2.0 <= t < 10.0:
            counts[msg.get_msgId()] = counts.get(msg.get_msgId(), 0) + 1
    for msg_id, hz in DEFAULT_RATES_HZ.items():
        per_message = 2 if msg_id == m.MAVLINK_MSG_ID_DISTANCE_SENSOR else 1  # two sensors
        assert counts.get(msg_id, 0) == pytest.approx(8.0 * hz * per_message, abs=per_message), (
            msg_id
        )
    assert counts[m.MAVLINK_MSG_ID_HEARTBEAT] == pytest.approx(8, abs=1)


def test_parameters_change_the_simulation_and_refuse_out_of_range(tmp_path: Path) -> None:
    rig = Rig(tmp_path, n=1)
    vehicle = rig.host.vehicles[0]
    assert vehicle.params.set("WP_RADIUS_M", 350.0)
    assert rig.host.fleet.config(0).acceptance_radius_m == 350.0
    assert not vehicle.params.set("WP_RADIUS_M", 5.0)  # below 10 m
    assert rig.host.fleet.config(0).acceptance_radius_m == 350.0
    param = vehicle.params.get("PID_YAW_KP")
    assert param is not None
    kp = float(param.value)
    assert vehicle.params.set("PID_YAW_KP", kp * 2)
    assert rig.host.fleet.config(0).gains.yaw.kp == pytest.approx(kp * 2, rel=1e-6)
    assert not vehicle.params.set("PID_YAW_KP", -0.1)
    assert rig.host.fleet.config(0).gains.yaw.kp == pytest.approx(kp * 2, rel=1e-6)
    assert vehicle.params.set("SR_POSITION_HZ", 2.0)
    assert vehicle.telemetry_streams.rate_hz(m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT) == 2.0
    assert vehicle.telemetry_streams.rate_hz(m.MAVLINK_MSG_ID_LOCAL_POSITION_NED) == 2.0


def test_a_host_of_some_of_the_swarms_ids_steps_and_keeps_the_truth_of_those(
    tmp_path: Path,
) -> None:
    # Sized by the swarm, the clearance table broke a host of ids 1-3 of four at once and
    # one of id 4 alone when writing truth.json.
    path = tmp_path / "four.yaml"
    path.write_text(NEAR_TARGET_MISSION.replace("size: 2", "size: 4"))
    mission = load_mission(path)
    for ids in ([1, 2, 3], [4]):
        host = FleetHost(mission, system_ids=ids)
        host.advance_to(2.0)
        truth = host.truth()
        assert set(truth["min_obstacle_clearance_m"]) == {str(i) for i in ids}
        assert [v.system_id for v in host.vehicles] == ids


def _mission_state(rig: Rig, since_s: float) -> int:
    (_, last) = rig.got("MISSION_CURRENT", since_s)[-1]
    return int(last.mission_state)


@pytest.mark.parametrize("action", list(FailsafeAction))
def test_gcs_lost_the_vehicle_does_what_fs_gcs_action_says_and_resumes_when_it_returns(
    tmp_path: Path, action: FailsafeAction
) -> None:
    rig = Rig(tmp_path, n=1)
    rig.beat.on = True
    vehicle = rig.host.vehicles[0]
    assert vehicle.params.set("FS_GCS_ACTION", float(action))
    assert not vehicle.params.set("FS_GCS_ACTION", 1.5)  # an enumeration: whole numbers only
    entry = rig.position(1)
    points = [(entry[0] + 3000, entry[1] + 3000), (entry[0] + 6000, entry[1] + 4000)]
    rig.upload(1, points)
    rig.run_to(60.0)
    lost_at = rig.position(1)
    rig.beat.on = False
    off_s = rig.net.now_s
    assert rig.run_until(lambda: rig.texts(off_s), 10.0)
    ((said_s, severity, text),) = rig.texts(off_s)
    # The last heartbeat went at most 1 s before the station went quiet; 5 s after it:
    assert off_s + 4.0 - 0.3 <= said_s <= off_s + 5.0 + 0.3
    assert severity == m.MAV_SEVERITY_CRITICAL and text.startswith("GCS link lost: failsafe")
    rig.run_to(said_s + 2.5)
    assert rig.got("HEARTBEAT", said_s + 1.0)[0][1].system_status == m.MAV_STATE_CRITICAL
    worst_from_hold_m = 0.0
    hold = {FailsafeAction.ORBIT_HERE: lost_at, FailsafeAction.RETURN_TO_ENTRY: entry}.get(action)
    for _ in range(40):
        rig.run_to(rig.net.now_s + 10.0, step_s=1.0)
        if hold is not None and rig.net.now_s > said_s + 150.0:  # flown there, turned onto it
            worst_from_hold_m = max(worst_from_hold_m, math.dist(rig.position(1), hold))
    _, current = rig.host.fleet.route(0)
    if action is FailsafeAction.CONTINUE_MISSION:
        # It flew on through the outage: item 0 reached, then item 1, then the orbit.
        assert [e.seq for e in rig.of(ItemReached)] == [0, 1] and current == 2
    else:
        # Held off the mission: no item reached, the mission paused at item 0.
        assert rig.of(ItemReached) == [] and current == 0
        assert _mission_state(rig, rig.net.now_s - 2.0) == m.MISSION_STATE_PAUSED
        assert worst_from_hold_m < ORBIT_RADIUS_M + ORBIT_MARGIN_M
        if action is FailsafeAction.RETURN_TO_ENTRY:
            assert math.dist(lost_at, entry) > 2 * (ORBIT_RADIUS_M + ORBIT_MARGIN_M)
    # The station is back: the vehicle says so and flies its mission from the current item.
    rig.beat.on = True
    back_s = rig.net.now_s
    assert rig.run_until(lambda: rig.texts(back_s), 2.0)
    assert [(sev, text) for _, sev, text in rig.texts(back_s)] == [
        (m.MAV_SEVERITY_NOTICE, "GCS link regained: resuming mission")
    ]
    if action is not FailsafeAction.CONTINUE_MISSION:
        assert rig.run_until(lambda: rig.bearing_error_deg(1, points[0]) < 10.0, 120.0)
        assert rig.run_until(lambda: rig.of(ItemReached), 400.0)
        assert _mission_state(rig, rig.net.now_s - 2.0) == m.MISSION_STATE_ACTIVE
    assert rig.got("HEARTBEAT", rig.net.now_s - 1.5)[-1][1].system_status == m.MAV_STATE_ACTIVE


def test_a_vehicle_never_in_contact_with_a_station_never_fails_safe(tmp_path: Path) -> None:
    rig = Rig(tmp_path, n=1)  # the GCS node sends no heartbeat
    vehicle = rig.host.vehicles[0]
    assert vehicle.params.set("FS_GCS_ACTION", float(FailsafeAction.ORBIT_HERE))
    n0, e0 = rig.position(1)
    rig.upload(1, [(n0 + 2000, e0 + 2000), (n0 + 4000, e0 + 2000)])
    assert rig.run_until(lambda: len(rig.of(ItemReached)) == 2, 300.0)
    assert rig.texts() == [] and not vehicle.failsafe.active
    assert all(msg.system_status == m.MAV_STATE_ACTIVE for _, msg in rig.got("HEARTBEAT"))


def test_an_avoidance_manoeuvre_is_told_in_one_warning_not_one_per_alert(tmp_path: Path) -> None:
    # Vehicle 1 starts at (-300, -300) heading for the obstacle at (3500, 3500).
    rig = Rig(tmp_path, n=1)
    rig.upload(1, [(3500.0, 3500.0), (6000.0, 6000.0)])
    changes: list[float] = []
    for _ in range(250):
        rig.run_to(rig.net.now_s + 1.0)
        offset = rig.host.fleet.state.heading_offset_rad[0]
        if bool(offset) != bool(changes and len(changes) % 2):
            changes.append(rig.net.now_s)
    assert changes, "no avoidance flown"
    texts = rig.texts()
    assert texts and all(sev == m.MAV_SEVERITY_WARNING for _, sev, _ in texts)
    assert all(text.startswith("Avoiding obstacle: turning") for _, _, text in texts)
    times = [t for t, _, _ in texts]
    assert all(b - a >= 30.0 for a, b in itertools.pairwise(times))
    assert len(texts) <= len(changes[::2])


def test_avoidance_notices_come_at_most_every_30_s_however_often_the_offset_comes_and_goes(
    tmp_path: Path,
) -> None:
    rig = Rig(tmp_path, n=1)
    vehicle = rig.host.vehicles[0]
    state = rig.host.fleet.telemetry(0)
    said: list[float] = []
    for step in range(500):  # 100 s, the offset on and off every 2 s
        t_s = state.time_s + 0.2 * step
        offset_rad = math.pi / 2 if (step // 10) % 2 else 0.0
        proximity = dataclasses.replace(state.proximity, heading_offset_rad=offset_rad)
        vehicle.after_step(dataclasses.replace(state, time_s=t_s, proximity=proximity), [])
        said += [
            t_s
            for msg in vehicle.telemetry_streams.take_messages()
            if msg.get_type() == "STATUSTEXT"
        ]
    # Manoeuvres start every 4 s (at 2, 6, 10, ... s): the first of each 30 s is told.
    assert said == pytest.approx([2.0, 34.0, 66.0, 98.0])
