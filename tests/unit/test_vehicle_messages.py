"""What the vehicle builds always encodes, whatever a station sets, and it keeps heartbeating.

A value in a parameter's declared range, or any value in a command's parameter,
must never leave the vehicle unable to encode a message: one message that cannot
be encoded used to take the whole flush with it, heartbeats included. The property
drives one simulated vehicle in lockstep from a station that sets parameters and
sends commands drawn over their whole ranges, then checks that the vehicle keeps
heartbeating, answers every command, encodes every message it sends, and can build
and encode every message it offers.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.links.lockstep import LockstepNetwork
from protocol.mission_file import Mission, load_mission
from protocol.node import Node
from protocol.params import float32
from protocol.service import Microservice
from simfleet.fleet_host import FleetHost
from simfleet.vehicle import DEFAULT_RATES_HZ, MavlinkVehicle, time_boot_ms
from tests.fleet_process import NEAR_TARGET_MISSION

m = mavlink
GCS = ("gcs", 0)
VEHICLE = ("v", 1)


class Station(Microservice):
    """Sends what it is given; keeps what arrives, with the time."""

    def __init__(self) -> None:
        super().__init__()
        self.got: list[tuple[float, MAVLinkMessage]] = []

    def handle_message(self, msg: MAVLinkMessage, now_s: float) -> None:
        self.got.append((now_s, msg))

    def send(self, msg: MAVLinkMessage) -> None:
        self._send(msg)

    def of(self, kind: str, after_s: float = -math.inf) -> list[MAVLinkMessage]:
        return [msg for t, msg in self.got if msg.get_type() == kind and t >= after_s]


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> Mission:
    path = Path(tmp_path_factory.mktemp("mission")) / "m.yaml"
    path.write_text(NEAR_TARGET_MISSION)
    return load_mission(path)


class Rig:
    def __init__(self, mission: Mission) -> None:
        self.host = FleetHost(mission, 1)
        self.vehicle: MavlinkVehicle = self.host.vehicles[0]
        self.station = Station()
        self.gcs = Node(255, 190, [self.station])
        self.net = LockstepNetwork(0)
        self.net.attach(self.gcs, GCS, outputs=[VEHICLE])
        self.net.attach(self.vehicle, VEHICLE, outputs=[GCS])

    def run_to(self, t_s: float) -> None:
        while self.net.now_s < t_s - 1e-9:
            t = min(self.net.now_s + 0.2, t_s)
            self.host.advance_to(t)
            self.net.advance_to(t)

    def send(self, msg: MAVLinkMessage) -> None:
        self.station.send(msg)
        self.net.flush()


def every_message_it_offers_encodes(vehicle: MavlinkVehicle, now_s: float) -> None:
    codec = Codec(vehicle.system_id, 1)
    for msg_id in DEFAULT_RATES_HZ:
        for msg in vehicle._build(msg_id, now_s):
            codec.encode(msg)


# -- the property ---------------------------------------------------------------------

COMMANDS = (
    m.MAV_CMD_REQUEST_MESSAGE,
    m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    m.MAV_CMD_GET_HOME_POSITION,
    m.MAV_CMD_SET_MESSAGE_INTERVAL,
    m.MAV_CMD_GET_MESSAGE_INTERVAL,
    m.MAV_CMD_DO_SET_MISSION_CURRENT,
    m.MAV_CMD_NAV_TAKEOFF,  # not handled: UNSUPPORTED
)
_OFFERED = sorted({*DEFAULT_RATES_HZ, m.MAVLINK_MSG_ID_AUTOPILOT_VERSION})
#: Any float32 a COMMAND_LONG parameter can carry, and the values that matter most.
command_param = st.one_of(
    st.floats(width=32),
    st.sampled_from([0.0, -1.0, 1.0, 1e-12, 0.4, 2.2e9, 3.4e38, math.inf, -math.inf]),
    st.sampled_from(_OFFERED).map(float),
)
command = st.tuples(st.sampled_from(COMMANDS), st.lists(command_param, min_size=7, max_size=7))
data_stream_request = st.tuples(
    st.sampled_from([0, *range(1, 13)]), st.integers(0, 0xFFFF), st.integers(0, 1)
)


#: A vehicle parameter: name, lowest and highest value, whether whole numbers only.
Declared = tuple[str, float, float, bool]


@st.composite
def settings_of(draw: st.DrawFn, vehicle_params: list[Declared]) -> list:
    """Some parameters, each set to a value in its declared range (its ends included),
    a whole number for an integral one."""
    chosen = draw(st.lists(st.sampled_from(vehicle_params), min_size=1, max_size=4, unique=True))
    out = []
    for name, low, high, integral in chosen:
        if integral:
            out.append((name, float(draw(st.integers(int(low), int(high))))))
            continue
        # What a PARAM_SET can carry: float32 values, the ends of the range included.
        value = draw(
            st.one_of(st.sampled_from([low, high]), st.floats(low, high))
            .map(float32)
            .filter(lambda v, low=low, high=high: low <= v <= high)
        )
        out.append((name, value))
    return out


def _declared(mission: Mission) -> list[Declared]:
    vehicle = FleetHost(mission, 1).vehicles[0]
    return [(p.name, p.min_value, p.max_value, p.integral) for p in vehicle.params]


@pytest.fixture(scope="module")
def declared(mission: Mission) -> list[Declared]:
    return _declared(mission)


def test_every_parameter_is_covered(declared: list[Declared]) -> None:
    assert {"PRX_RANGE_M", "SR_POSITION_HZ", "PID_YAW_KP", "WP_RADIUS_M", "FS_GCS_ACTION"} <= {
        name for name, _, _, _ in declared
    }
    assert all(math.isfinite(low) and math.isfinite(high) for _, low, high, _ in declared)


@settings(
    max_examples=100,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_whatever_a_station_sets_in_range_every_message_encodes_and_the_vehicle_heartbeats(
    mission: Mission, declared: list[Declared], data: st.DataObject
) -> None:
    rig = Rig(mission)
    rig.run_to(1.0)
    for name, value in data.draw(settings_of(declared), label="params"):
        rig.send(m.MAVLink_param_set_message(1, 1, name.encode(), value, m.MAV_PARAM_TYPE_REAL32))
        rig.run_to(rig.net.now_s + 0.2)
        assert rig.vehicle.params[name] == pytest.approx(value, rel=1e-6)
    commands = data.draw(st.lists(command, max_size=4), label="commands")
    for cmd, params in commands:
        rig.send(m.MAVLink_command_long_message(1, 1, cmd, 0, *params))
    for stream_id, rate_hz, start in data.draw(
        st.lists(data_stream_request, max_size=2), label="data streams"
    ):
        rig.send(m.MAVLink_request_data_stream_message(1, 1, stream_id, rate_hz, start))
    start_s = rig.net.now_s
    rig.run_to(start_s + 4.0)
    assert len(rig.station.of("HEARTBEAT", start_s)) >= 3  # 4 at 1 Hz, give or take the phase
    assert len(rig.station.of("COMMAND_ACK", start_s)) == len(commands)
    every_message_it_offers_encodes(rig.vehicle, rig.net.now_s)
    assert rig.vehicle.counters.unencodable == 0


def test_the_ends_of_every_declared_range_can_be_set_over_the_wire(mission: Mission) -> None:
    rig = Rig(mission)
    ends = [(p.name, end) for p in rig.vehicle.params for end in (p.min_value, p.max_value)]
    for name, end in ends:
        rig.send(m.MAVLink_param_set_message(1, 1, name.encode(), end, m.MAV_PARAM_TYPE_REAL32))
    rig.run_to(0.2)
    values = {(v.param_id, v.param_value) for v in rig.station.of("PARAM_VALUE")}
    assert all((name, float32(end)) in values for name, end in ends)


# -- the defects the property found, one by one -------------------------------------


def test_distance_sensor_encodes_at_both_ends_of_the_proximity_range(mission: Mission) -> None:
    rig = Rig(mission)
    for range_m in (0.0, 655.34, 655.36, 2000.0):
        assert rig.vehicle.params.set("PRX_RANGE_M", range_m)
        for msg in rig.vehicle._build(m.MAVLINK_MSG_ID_DISTANCE_SENSOR, 0.0):
            Codec(1, 1).encode(msg)
            assert msg.min_distance <= msg.max_distance <= 65534
            assert msg.current_distance == msg.max_distance + 1  # nothing in range: clear


def test_a_proximity_range_above_655_m_no_longer_silences_the_vehicle(mission: Mission) -> None:
    rig = Rig(mission)
    rig.send(m.MAVLink_param_set_message(1, 1, b"PRX_RANGE_M", 2000.0, m.MAV_PARAM_TYPE_REAL32))
    rig.run_to(5.0)
    assert len(rig.station.of("HEARTBEAT", 1.0)) >= 3
    sensors = rig.station.of("DISTANCE_SENSOR", 1.0)
    assert sensors and {s.max_distance for s in sensors} == {65534}


def test_sys_status_says_battery_voltage_not_sent(mission: Mission) -> None:
    (status,) = Rig(mission).vehicle._build(m.MAVLINK_MSG_ID_SYS_STATUS, 0.0)
    assert status.voltage_battery == 0xFFFF and status.current_battery == -1
    assert status.battery_remaining == -1


def test_autopilot_version_advertises_the_parameter_servers_bytewise_encoding(
    mission: Mission,
) -> None:
    rig = Rig(mission)
    rig.send(
        m.MAVLink_command_long_message(
            1, 1, m.MAV_CMD_REQUEST_MESSAGE, 0, m.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
        )
    )
    rig.run_to(0.2)
    (version,) = rig.station.of("AUTOPILOT_VERSION")
    caps = version.capabilities
    for bit in (
        m.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
        m.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
        m.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
    ):
        assert caps & bit
    assert not caps & m.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST


def test_time_boot_ms_rounds_to_the_millisecond_and_wraps_at_2_to_the_32() -> None:
    assert time_boot_ms(150.8) == 150_800  # int() gave 150799
    assert time_boot_ms(0.0) == 0
    assert time_boot_ms(2**32 / 1000.0) == 0
    assert time_boot_ms(2**32 / 1000.0 + 5.0) == 5000


def test_every_kinematic_message_still_encodes_after_49_7_days(mission: Mission) -> None:
    rig = Rig(mission)
    rig.run_to(0.4)
    vehicle = rig.vehicle
    late_s = 50 * 86400.0
    vehicle.after_step(dataclasses.replace(vehicle._state, time_s=late_s), [])
    every_message_it_offers_encodes(vehicle, late_s + 0.05)
    (gpi,) = vehicle._build(m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, late_s + 0.05)
    assert gpi.time_boot_ms == round((late_s + 0.05) * 1000) % 2**32


def test_huge_and_tiny_message_intervals_are_answered(mission: Mission) -> None:
    rig = Rig(mission)
    gpi = m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
    replies: list[Any] = []
    for interval_us in (3e9, 1.0):
        for cmd, p2 in (
            (m.MAV_CMD_SET_MESSAGE_INTERVAL, interval_us),
            (m.MAV_CMD_GET_MESSAGE_INTERVAL, 0),
        ):
            rig.send(m.MAVLink_command_long_message(1, 1, cmd, 0, gpi, p2, 0, 0, 0, 0, 0))
        rig.run_to(rig.net.now_s + 0.2)
        replies.extend(rig.station.of("MESSAGE_INTERVAL"))
        rig.station.got.clear()
    assert [r.interval_us for r in replies] == [2**31 - 1, 20_000]
