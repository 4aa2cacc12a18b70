"""A vehicle under a flood of spoofed senders keeps its tables bounded and its station served.

A real simulated vehicle (``FleetHost``, as the lockstep tests build it) and a real
station node talk over the in-process lockstep network, while datagrams from 10,000
spoofed addresses (heartbeats claiming random systems and the station's own ids, cut
frames, MISSION_COUNT openings) are fed to the vehicle between steps. The node's peer,
source (route) and tail tables, the signing stream table and the mission server's
transfer state stay within their caps, telemetry keeps reaching the station at its
rate, and the station's upload is served.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.links.lockstep import LockstepNetwork
from protocol.mission_client import MissionClient, TransferDone
from protocol.mission_file import Mission, load_mission
from protocol.mission_items import MissionItem
from protocol.node import MAX_PEERS, MAX_SOURCE_ADDRESSES, MAX_SOURCES, MAX_TAILS, Node
from protocol.service import Microservice
from protocol.signing import MAX_STREAMS, SigningSession, key_from_text
from simfleet.fleet_host import FleetHost
from tests.fleet_process import NEAR_TARGET_MISSION

m = mavlink
STATION = ("127.0.0.1", 14550)
VEHICLE = ("127.0.0.1", 14601)
SPOOFERS = 10_000


class Telemetry(Microservice):
    """Keeps the times GLOBAL_POSITION_INT arrived."""

    def __init__(self) -> None:
        super().__init__()
        self.positions_s: list[float] = []

    def handle_global_position_int(self, msg: MAVLinkMessage, now_s: float) -> None:
        self.positions_s.append(now_s)


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> Mission:
    path = Path(tmp_path_factory.mktemp("mission")) / "m.yaml"
    path.write_text(NEAR_TARGET_MISSION)
    return load_mission(path)


def route(n: int) -> list[MissionItem]:
    return [
        MissionItem.waypoint(i, 55.8721 + 0.001 * i, -4.2882, 1228.65, current=(i == 0))
        for i in range(n)
    ]


def spoofed(index: int, rng: np.random.Generator) -> tuple[bytes, tuple[str, int]]:
    """One spoofed datagram from port ``index``.

    A quarter claim the station's own ids with a heartbeat (the route table's worst
    case; an unsigned sender that also spoke the station's mission protocol under its
    ids could not be told from it: that is what signing is for); the rest claim random
    ids and send heartbeats, MISSION_COUNT openings or parameter reads.
    """
    kind = index % 3
    if index % 4 == 0:
        system_id, component_id, kind = 255, 190, 0
    else:
        system_id, component_id = int(rng.integers(1, 255)), int(rng.integers(0, 256))
    codec = Codec(system_id, component_id)
    if kind == 0:
        msg = m.MAVLink_heartbeat_message(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    elif kind == 1:
        msg = m.MAVLink_mission_count_message(1, 1, 5, m.MAV_MISSION_TYPE_MISSION)
    else:
        msg = m.MAVLink_param_request_read_message(1, 1, b"WPNAV_RADIUS", -1)
    frame = codec.encode(msg)
    if index % 5 == 0:
        frame = frame[:-3]  # cut: leaves a tail
    return frame, ("10.0.0.1", 1024 + index)


def test_ten_thousand_spoofed_peers_leave_the_vehicles_tables_capped_and_its_station_served(
    mission: Mission,
) -> None:
    host = FleetHost(mission, 1)
    vehicle = host.vehicles[0]
    telemetry = Telemetry()
    client = MissionClient(vehicle.system_id, own_system_id=255, own_component_id=190)
    station = Node(255, 190, [telemetry, client])
    network = LockstepNetwork(0)
    network.attach(vehicle, VEHICLE, outputs=[STATION])
    network.attach(station, STATION, outputs=[VEHICLE])
    rng = np.random.default_rng(7)
    dt = host.control_dt_s
    sent = 0
    while host.time_s < 10.0:
        # 1,000 spoofed datagrams a second of flight, between the real ones.
        for _ in range(round(1000 * dt)):
            if sent < SPOOFERS:
                data, addr = spoofed(sent, rng)
                vehicle.receive_datagram(data, addr, network.now_s)
                sent += 1
        network.advance_to(host.time_s + dt)
        host.advance_to(host.time_s + dt)
        if math.isclose(host.time_s, 5.0, abs_tol=dt / 2):
            token = client.upload(route(4), network.now_s)
    assert sent == SPOOFERS
    assert len(vehicle.peers) <= MAX_PEERS
    assert len(vehicle._sources) <= MAX_SOURCES
    assert all(len(s.addresses) <= MAX_SOURCE_ADDRESSES for s in vehicle._sources.values())
    assert sum(len(v) for v in vehicle._sources_of_system.values()) == len(vehicle._sources)
    assert len(vehicle._tails) <= MAX_TAILS
    # The station heard the vehicle's position at its rate all along (4 Hz by default).
    gaps = np.diff([0.0, *telemetry.positions_s, host.time_s])
    assert gaps.max() < 1.0
    done = [e for e in client.take_events() if isinstance(e, TransferDone)]
    assert [e.token for e in done] == [token]
    assert done[0].mav_result == m.MAV_MISSION_ACCEPTED
    assert [item.x for item in vehicle.mission.items] == [item.x for item in route(4)]


def test_a_keyed_vehicles_stream_table_stays_capped_under_signed_streams_from_every_link() -> None:
    key = key_from_text("flood")
    vehicle = Node(1, 1, signing=SigningSession(key), wall_clock=lambda: 1.8e9)
    for index in range(3 * MAX_STREAMS):
        sender = Codec(index % 250 + 1, 190)
        sender.use_signing(SigningSession(key, link_id=index // 250))
        frame = sender.encode(
            m.MAVLink_heartbeat_message(m.MAV_TYPE_GCS, 0, 0, 0, 0, 3), 1.8e9 + index
        )
        vehicle.receive_datagram(frame, ("10.0.0.1", 1024 + index), float(index))
    assert vehicle.counters.signed == 3 * MAX_STREAMS
    assert vehicle.signing is not None
    assert len(vehicle.signing._streams) <= MAX_STREAMS
