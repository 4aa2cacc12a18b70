"""The ground station and the fleet in lockstep: deterministic, and its plans visible to others."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from gcs.launcher import run_lockstep
from gcs.station import GroundStation
from protocol.links.lockstep import LockstepNetwork
from protocol.mission_client import MissionClient, Operation, TransferDone
from protocol.mission_file import Mission, load_mission
from protocol.node import Node
from simfleet.fleet_host import FleetHost

ROOT = Path(__file__).resolve().parents[2]


def short_paper_mission(time_limit_s: float) -> Mission:
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    return replace(mission, search=replace(mission.search, time_limit_s=time_limit_s))


def test_lockstep_run_is_a_pure_function_of_mission_and_seed(tmp_path: Path) -> None:
    mission = short_paper_mission(150.0)
    first = run_lockstep(mission, tmp_path / "a", seed=5)
    second = run_lockstep(mission, tmp_path / "b", seed=5)
    other = run_lockstep(mission, tmp_path / "c", seed=6)
    strip = lambda report: {k: v for k, v in report.items() if k != "wall_time_s"}  # noqa: E731
    assert strip(first.report) == strip(second.report)
    assert (tmp_path / "a" / "events.jsonl").read_text() == (
        tmp_path / "b" / "events.jsonl"
    ).read_text()
    assert first.truth == second.truth
    assert first.report["waypoints_sent"] != other.report["waypoints_sent"] or (
        first.report["distance_flown_m"] != other.report["distance_flown_m"]
    )
    assert json.loads((tmp_path / "a" / "report.json").read_text())["seed"] == 5


def test_another_gcs_downloading_a_vehicles_mission_sees_the_plan_the_station_sent() -> None:
    mission = short_paper_mission(600.0)
    host = FleetHost(mission)
    network = LockstepNetwork(0)
    for vehicle in host.vehicles:
        network.attach(vehicle, ("vehicle", 14600 + vehicle.system_id), outputs=[("gcs", 14550)])
    station = GroundStation(mission.plan())
    network.attach(station, ("gcs", 14550))
    watcher = MissionClient(2, own_system_id=250, own_component_id=190)
    # Like `mavproxy.py --master udpout:...`, the tool sends to the vehicle it watches.
    network.attach(Node(250, 190, [watcher]), ("tool", 15000), outputs=[("vehicle", 14602)])
    dt = host.control_dt_s
    while host.time_s < 120.0:
        network.advance_to(host.time_s + dt)
        host.advance_to(host.time_s + dt)
    token = watcher.download(network.now_s)
    done: list[TransferDone] = []
    while not done:
        network.advance_to(host.time_s + dt)
        host.advance_to(host.time_s + dt)
        done = [
            e for e in watcher.take_events()
            if isinstance(e, TransferDone) and e.token == token
        ]  # fmt: skip
    (result,) = done
    assert result.ok and result.operation is Operation.DOWNLOAD
    sent = [(w.north_m, w.east_m) for w in station.dispatcher.held(2)]
    got = [mission.origin.from_degE7(item.x, item.y) for item in result.items]
    assert len(got) >= 1
    # The vehicle holds the station's newest plan, possibly one point further along.
    assert all(
        abs(gn - sn) < 0.05 and abs(ge - se) < 0.05
        for (gn, ge), (sn, se) in zip(got, sent[len(sent) - len(got) :], strict=True)
    ), (got, sent)


GRID_POINT_IN_OBSTACLE = """
name: grid-point-in-obstacle
origin: {lat: 55.8721, lon: -4.2882}
altitude_m: 1228.65
area: {north_m: [0, 2000], east_m: [0, 2000]}
swarm: {size: 1, entry: {north_m: -300, east_m: -300}}
search:
  {strategy: paper, bits_per_axis: 1, pinpointers: 1, acceptance_radius_m: 60,
   time_limit_s: 1800, seed: 1}
world:
  obstacles:
    - {north_m: 1500, east_m: 1500, radius_m: 120}
"""


def test_a_waypoint_inside_an_obstacle_is_given_up_and_the_search_goes_on(tmp_path: Path) -> None:
    path = tmp_path / "mission.yaml"
    # Grid point (1500, 1500) lies at the centre of an obstacle (of the largest radius the
    # loader takes) wider than the acceptance radius: the vehicle cannot reach it and,
    # without a watchdog, circled it until the time limit.
    path.write_text(GRID_POINT_IN_OBSTACLE)
    outcome = run_lockstep(load_mission(path), tmp_path / "run", plot=False)
    events = [json.loads(line) for line in (tmp_path / "run" / "events.jsonl").open()]
    abandoned = [e for e in events if e["kind"] == "WaypointAbandoned"]
    assert abandoned[0]["north_m"] == abandoned[0]["east_m"] == 1500.0
    assert abandoned[0]["reason"] == "avoidance alerts near it"
    assert outcome.report["end_reason"] == "complete"
    assert outcome.report["sim_time_s"] < 1500.0
    # Nothing but the obstacle's inside is left unseen.
    assert outcome.report["coverage_fraction"] > 0.98
    assert outcome.truth["min_obstacle_clearance_m"]["1"] > 0.0
    # The end is stamped no earlier than anything it followed from.
    (ended,) = [e for e in events if e["kind"] == "MissionEnded"]
    assert ended["t_s"] >= max(e["t_s"] for e in events)
