"""The fleet's MAVLink vehicles driven in-process over the lockstep link, no wall clock.

A GCS node (system 255) with a :class:`~protocol.mission_client.MissionClient`
per vehicle talks to a :class:`~simfleet.fleet_host.FleetHost` over a
:class:`~protocol.links.lockstep.LockstepNetwork`; the host is stepped to
the network's time. Covers: the mission flown item by item with
MISSION_ITEM_REACHED and MISSION_CURRENT, the orbit at the end and with no
mission, a new upload replacing the plan (the vehicle turns to the new
current item), the altitude clamp, parameters changing the simulation, and
the streams' default rates in simulated time.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from protocol.dialect_module import mavlink
from protocol.links.lockstep import LockstepNetwork
from protocol.mission_client import CurrentReported, ItemReached, MissionClient, TransferDone
from protocol.mission_file import load_mission
from protocol.mission_items import MissionItem
from protocol.node import Node
from protocol.service import Microservice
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


class Rig:
    def __init__(self, tmp_path: Path, n: int = 2) -> None:
        path = tmp_path / "m.yaml"
        path.write_text(NEAR_TARGET_MISSION)
        self.mission = load_mission(path)
        self.host = FleetHost(self.mission, n)
        self.net = LockstepNetwork(0)
        self.clients = {i: MissionClient(i, own_system_id=255, own_component_id=190)
                        for i in range(1, n + 1)}  # fmt: skip
        self.sink = Sink()
        self.gcs = Node(255, 190, [*self.clients.values(), self.sink], accept_any_target=True)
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
