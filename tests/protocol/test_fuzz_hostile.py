"""Hostile input: every message of the dialect, with extreme fields, to a real vehicle and station.

Frames with a correct CRC of every message the generated dialect knows (common plus
the project's), each field drawn from its type's extremes (NaN, infinities, zero, the
smallest and largest integers, unknown enum values, empty, full-length unterminated
and non-UTF-8 strings) or from ordinary values, mixed with random sequences of the
mission and parameter protocols, are fed to:

- a simulated vehicle (``FleetHost``, as the lockstep tests build it), stepped between
  frames: no exception leaves it; its mission changes only together with an ACCEPTED
  MISSION_ACK (a complete, valid transfer), its parameters only through a PARAM_SET
  naming them with a value in range; its route and its state stay finite;
- the ground station (``GroundStation``), woken between frames: no exception leaves it
  and no NaN or infinite position or fitness reaches the search strategy.

``HOSTILE_FUZZ_EXAMPLES=N`` raises the number of examples per property (the default
keeps the suite at about a minute); the seed is fixed (``derandomize``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_fuzz_mission import mission_messages, valid_frame
from test_mission_harness import make_items

from gcs.fleet_view import SensorReading
from gcs.station import GroundStation
from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.mission_file import Mission, load_mission
from protocol.mission_items import ItemRules
from protocol.params import float32
from simfleet.fleet_host import FleetHost
from simfleet.vehicle import MavlinkVehicle
from tests.fleet_process import NEAR_TARGET_MISSION

m = mavlink
EXAMPLES = int(os.environ.get("HOSTILE_FUZZ_EXAMPLES", "250"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    derandomize=True,
)
STATION_ADDR = ("127.0.0.1", 14550)
VEHICLE_ADDR = ("127.0.0.1", 14601)
STATION_IDS = (255, 190)
MESSAGE_IDS = sorted(m.mavlink_map)
PROTOCOL_IDS = [
    m.MAVLINK_MSG_ID_MISSION_COUNT,
    m.MAVLINK_MSG_ID_MISSION_ITEM_INT,
    m.MAVLINK_MSG_ID_MISSION_ITEM,
    m.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
    m.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
    m.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
    m.MAVLINK_MSG_ID_MISSION_SET_CURRENT,
    m.MAVLINK_MSG_ID_MISSION_ACK,
    m.MAVLINK_MSG_ID_PARAM_SET,
    m.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
    m.MAVLINK_MSG_ID_PARAM_REQUEST_LIST,
    m.MAVLINK_MSG_ID_COMMAND_LONG,
    m.MAVLINK_MSG_ID_COMMAND_INT,
]
TELEMETRY_IDS = [
    m.MAVLINK_MSG_ID_HEARTBEAT,
    m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    m.MAVLINK_MSG_ID_PRIMARY_SENSOR,
    m.MAVLINK_MSG_ID_PROXIMITY_STATE,
    m.MAVLINK_MSG_ID_MISSION_CURRENT,
    m.MAVLINK_MSG_ID_MISSION_ITEM_REACHED,
    m.MAVLINK_MSG_ID_ATTITUDE,
    m.MAVLINK_MSG_ID_SYSTEM_TIME,
]
_INT_RANGES = {
    "int8_t": (-(2**7), 2**7 - 1),
    "uint8_t": (0, 2**8 - 1),
    "uint8_t_mavlink_version": (0, 2**8 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}
_EXTREME_FLOATS = [math.nan, math.inf, -math.inf, 0.0, -0.0, 3.4e38, -3.4e38, 1e-45, 1.0, -1.0]
_STRINGS = [b"", b"WPNAV_RADIUS", b"ALT_KP", b"\xff\xfe\x80", b"X" * 64, b"\x00X", b"%s%n"]


def field_value(ftype: str, name: str, length: int) -> st.SearchStrategy[Any]:
    """One field's value (a list for a numeric array), drawn from its type's extremes."""
    if ftype == "char":
        return st.sampled_from(_STRINGS) | st.binary(max_size=max(length, 1))
    if ftype in ("float", "double"):
        one: st.SearchStrategy[Any] = st.sampled_from(_EXTREME_FLOATS) | st.floats(
            width=32 if ftype == "float" else 64
        )
    else:
        low, high = _INT_RANGES[ftype]
        special = [low, high, 0, 1, min(high, 255)]
        if name == "target_system":
            special += [0, 1, 1, 1]  # mostly for the vehicle, or broadcast
        elif name == "target_component":
            special += [0, 1, 1]
        one = st.sampled_from(special) | st.integers(low, high)
    return st.lists(one, min_size=length, max_size=length) if length else one


@st.composite
def payload_of(draw: st.DrawFn, msgid: int) -> bytes:
    """A full payload for message ``msgid``, each field drawn by ``field_value``."""
    cls = m.mavlink_map[msgid]
    values: list[Any] = []
    for name, length in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True):
        ftype = cls.fieldtypes[cls.fieldnames.index(name)]
        value = draw(field_value(ftype, name, length))
        if ftype == "char":
            values.append(value)
        elif isinstance(value, list):
            values.extend(value)
        else:
            values.append(value)
    return cls.unpacker.pack(*values)


@st.composite
def hostile_frames(draw: st.DrawFn, ids: list[int], senders: list[tuple[int, int]]) -> list[bytes]:
    """Valid-CRC frames: any message of the dialect, or mostly ``ids``, with extreme fields."""
    out = []
    for _ in range(draw(st.integers(1, 30))):
        msgid = draw(st.sampled_from(ids) | st.sampled_from(MESSAGE_IDS))
        sender = draw(st.sampled_from(senders))
        out.append(valid_frame(msgid, draw(payload_of(msgid)), sender))
    return out


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> Mission:
    path = Path(tmp_path_factory.mktemp("mission")) / "m.yaml"
    path.write_text(NEAR_TARGET_MISSION)
    return load_mission(path)


@pytest.mark.parametrize("msgid", MESSAGE_IDS)
@settings(max_examples=2, derandomize=True, deadline=None)
@given(data=st.data())
def test_every_message_of_the_dialect_has_a_payload_strategy(
    msgid: int, data: st.DataObject
) -> None:
    # The properties draw from every message id; each one packs (no field type missed).
    payload = data.draw(payload_of(msgid))
    assert len(payload) == m.mavlink_map[msgid].unpacker.size


# -- the vehicle ------------------------------------------------------------------------
def param_sets(frame: bytes) -> set[str]:
    """The parameter a frame, if it is a PARAM_SET for this vehicle, names."""
    msgs = Codec(0, 0).decode_datagram(frame)
    return {
        msg.param_id
        for msg in msgs
        if msg.get_type() == "PARAM_SET"
        and msg.target_system in (0, 1)
        and msg.target_component in (0, 1)
    }


def accepted_acks(out: list[tuple[bytes, Any]]) -> int:
    rx = Codec(0, 0)
    return sum(
        1
        for data, _ in out
        for msg in rx.decode_datagram(data)
        if msg.get_type() == "MISSION_ACK" and msg.type == m.MAV_MISSION_ACCEPTED
    )


def check_vehicle(vehicle: MavlinkVehicle) -> None:
    rules = ItemRules()
    assert all(rules.check(item) == m.MAV_MISSION_ACCEPTED for item in vehicle.mission.items)
    route, _current = vehicle.fleet.route(vehicle.index)
    for w in route:
        assert math.isfinite(w.north_m) and math.isfinite(w.east_m)
        assert math.isfinite(w.altitude_m)
    state = vehicle.fleet.telemetry(vehicle.index)
    assert all(map(math.isfinite, (state.north_m, state.east_m, state.down_m)))


def feed_and_check(host: FleetHost, vehicle: MavlinkVehicle, frame: bytes) -> None:
    """Feed one frame, check the laws, step the vehicle and check it again."""
    items = vehicle.mission.items
    values = {p.name: p.value for p in vehicle.params}
    vehicle.receive_datagram(frame, STATION_ADDR, host.time_s)
    out = vehicle.datagrams_to_send(host.time_s)
    if vehicle.mission.items != items:
        assert accepted_acks(out), "the mission changed without an ACCEPTED ACK"
    named = param_sets(frame)
    for p in vehicle.params:
        if p.value != values[p.name]:
            assert p.name in named, f"{p.name} changed without a PARAM_SET"
            assert math.isfinite(p.value) and p.min_value <= p.value <= p.max_value
    host.advance_to(host.time_s + host.control_dt_s)
    vehicle.handle_timer(host.time_s)
    vehicle.datagrams_to_send(host.time_s)
    check_vehicle(vehicle)


@FUZZ
@given(data=st.data())
def test_hostile_frames_never_raise_and_change_the_vehicle_only_through_valid_transfers(
    mission: Mission, data: st.DataObject
) -> None:
    host = FleetHost(mission, 1)
    vehicle = host.vehicles[0]
    for frame in data.draw(hostile_frames(PROTOCOL_IDS, [STATION_IDS, (245, 190), (1, 1)])):
        feed_and_check(host, vehicle, frame)


@st.composite
def param_sets_of(draw: st.DrawFn, names: list[str]) -> list[MAVLinkMessage]:
    """PARAM_SETs of the vehicle's own parameters (and unknown ones) with extreme values."""
    out = []
    for _ in range(draw(st.integers(1, 10))):
        name = draw(st.sampled_from(names) | st.sampled_from(_STRINGS))
        value = draw(field_value("float", "param_value", 0))
        ptype = draw(st.sampled_from([m.MAV_PARAM_TYPE_REAL32, m.MAV_PARAM_TYPE_INT32, 0, 200]))
        out.append(m.MAVLink_param_set_message(1, 1, name, value, ptype))
    return out


@FUZZ
@given(data=st.data())
def test_random_mission_and_parameter_sequences_change_the_vehicle_only_when_complete(
    mission: Mission, data: st.DataObject
) -> None:
    host = FleetHost(mission, 1)
    vehicle = host.vehicles[0]
    names = [p.name.encode() for p in vehicle.params]
    msgs = data.draw(mission_messages())
    for param_set in data.draw(param_sets_of(names)):
        msgs.insert(data.draw(st.integers(0, len(msgs))), param_set)
    for msg in msgs:
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.get_type() == "PARAM_SET":
            sender = STATION_IDS
        feed_and_check(host, vehicle, Codec(*sender).encode(msg))


def test_a_complete_upload_and_a_param_set_in_range_do_change_the_vehicle(
    mission: Mission,
) -> None:
    # The laws above are not vacuous: what they allow does happen, checked the same way.
    host = FleetHost(mission, 1)
    vehicle = host.vehicles[0]
    station = Codec(*STATION_IDS)
    items = make_items(3)
    frames = [station.encode(m.MAVLink_mission_count_message(1, 1, 3, 0))]
    frames += [station.encode(item.to_message(1, 1)) for item in items]
    param = next(p for p in vehicle.params if not p.is_int and p.min_value < p.max_value)
    value = float32((param.min_value + param.max_value) / 2)
    frames.append(
        station.encode(
            m.MAVLink_param_set_message(1, 1, param.name.encode(), value, param.param_type)
        )
    )
    for frame in frames:
        feed_and_check(host, vehicle, frame)
    assert vehicle.mission.items == tuple(items)
    assert vehicle.params[param.name] == value


# -- the station -------------------------------------------------------------------------
class Strategy:
    """Stands between the station and its real strategy, checking what reaches it."""

    def __init__(self, real: Any) -> None:
        self._real = real

    def __getattr__(self, name: str) -> Any:
        return getattr(self._real, name)

    def observe_reading(
        self, sid: int, t: float, north_m: float, east_m: float, fit: float
    ) -> None:
        assert all(map(math.isfinite, (t, north_m, east_m, fit))), (north_m, east_m, fit)
        self._real.observe_reading(sid, t, north_m, east_m, fit)


def discovered(station: GroundStation, system_ids: list[int]) -> None:
    """Vehicles the station has heard a heartbeat from and been told its time."""
    for sid in system_ids:
        codec = Codec(sid, 1)
        hb = m.MAVLink_heartbeat_message(m.MAV_TYPE_HELICOPTER, 0, 0, 0, m.MAV_STATE_ACTIVE, 3)
        station.receive_datagram(codec.encode(hb), ("127.0.0.1", 14600 + sid), 0.0)
    station.handle_timer(0.0)
    station.datagrams_to_send(0.0)


@FUZZ
@given(data=st.data())
def test_hostile_frames_never_raise_in_the_station_nor_feed_the_search_non_finite_values(
    mission: Mission, data: st.DataObject
) -> None:
    logged: list[Any] = []
    station = GroundStation(mission.plan(), on_event=lambda t, event: logged.append(event))
    station.strategy = Strategy(station.strategy)  # type: ignore[assignment]
    discovered(station, [1, 2])
    frames = data.draw(hostile_frames(TELEMETRY_IDS, [(1, 1), (2, 1), (3, 1), (1, 191)]))
    now_s = 0.0
    for frame in frames:
        now_s += 0.05
        station.receive_datagram(frame, ("127.0.0.1", 14601), now_s)
        station.handle_timer(now_s)
        station.datagrams_to_send(now_s)
    for event in logged:
        if isinstance(event, SensorReading):
            values = (event.north_m, event.east_m, event.fitness, event.scan_radius_m)
            assert all(map(math.isfinite, values)), event
    for view in station.fleet.vehicles.values():
        for value in (view.north_m, view.east_m, view.fitness, view.heading_offset_deg):
            assert value is None or math.isfinite(value)
    station.status_line()
    station.report(1.0)


def test_a_non_finite_primary_sensor_reading_is_dropped_and_counted(mission: Mission) -> None:
    station = GroundStation(mission.plan())
    discovered(station, [1])
    codec = Codec(1, 1)
    for fitness, radius in ((math.nan, 10.0), (0.5, math.inf), (0.5, math.nan), (-math.inf, 1.0)):
        msg = m.MAVLink_primary_sensor_message(1000, 558721000, -42882000, 0, 0, fitness, radius)
        station.receive_datagram(codec.encode(msg), VEHICLE_ADDR, 0.1)
    station.process(0.2)
    assert station.fleet.dropped_readings == 4
    assert station.fleet.vehicles[1].fitness is None


def test_a_non_finite_avoidance_heading_offset_is_dropped_and_counted(mission: Mission) -> None:
    station = GroundStation(mission.plan())
    discovered(station, [1])
    msg = m.MAVLink_proximity_state_message(1000, 1, 0, math.nan, math.nan, 150.0, math.nan)
    station.receive_datagram(Codec(1, 1).encode(msg), VEHICLE_ADDR, 0.1)
    assert station.fleet.dropped_readings == 1
    assert math.isfinite(station.fleet.vehicles[1].heading_offset_deg)
