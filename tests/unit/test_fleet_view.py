"""The GCS's fleet view is built from telemetry alone."""

from __future__ import annotations

import itertools

from gcs.fleet_view import (
    MAX_TRACK_POINTS,
    REBOOT_CONFIRM_S,
    FleetView,
    SensorReading,
    StatusText,
    VehicleDiscovered,
    VehicleFound,
    VehicleLost,
    VehicleRebooted,
    WaypointReached,
)
from geometry.frames import GeoOrigin
from protocol.dialect_module import MAVLinkMessage, mavlink

ORIGIN = GeoOrigin(55.8721, -4.2882)


def from_vehicle(msg: MAVLinkMessage, sysid: int) -> MAVLinkMessage:
    """Give ``msg`` the header a vehicle's frame would carry, as the decoder does."""
    codec = mavlink.MAVLink(None, sysid, 1)
    (decoded,) = codec.parse_buffer(msg.pack(codec))
    return decoded


def heartbeat(sysid: int, kind: int = mavlink.MAV_TYPE_HELICOPTER) -> MAVLinkMessage:
    return from_vehicle(
        mavlink.MAVLink_heartbeat_message(kind, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 4, 3), sysid
    )


def test_vehicles_discovered_from_heartbeats_then_lost_after_three_silent_seconds_and_found() -> (
    None
):
    view = FleetView(ORIGIN)
    view.handle_message(heartbeat(2), 10.0)
    view.handle_message(heartbeat(255, mavlink.MAV_TYPE_GCS), 10.0)
    assert view.take_events() == [VehicleDiscovered(2, 10.0)]
    assert view.get_timer() == 13.0
    view.handle_timer(12.9)
    assert view.take_events() == []
    view.handle_timer(13.0)
    assert view.take_events() == [VehicleLost(2, 13.0)]
    assert view.online() == []
    view.handle_message(heartbeat(2), 20.0)
    assert view.take_events() == [VehicleFound(2, 20.0)]


def test_sensor_reading_is_reported_in_the_local_frame_on_the_vehicles_clock() -> None:
    view = FleetView(ORIGIN)
    view.handle_message(heartbeat(1), 0.0)
    view.take_events()
    lat, lon = ORIGIN.to_degE7(2500.0, 2800.0)
    view.handle_message(
        from_vehicle(
            mavlink.MAVLink_primary_sensor_message(61_500, lat, lon, 2500, 2800, 0.4, 250), 1
        ),
        1.0,
    )
    (reading,) = view.take_events()
    assert isinstance(reading, SensorReading)
    assert reading.time_s == 61.5
    assert abs(reading.north_m - 2500.0) < 0.05 and abs(reading.east_m - 2800.0) < 0.05
    assert abs(reading.fitness - 0.4) < 1e-6  # float32 on the wire


def test_positions_accumulate_distance_flown_and_waypoint_reached_is_an_event() -> None:
    view = FleetView(ORIGIN)
    view.handle_message(heartbeat(3), 0.0)
    for i, north in enumerate((0.0, 300.0, 700.0)):
        lat, lon = ORIGIN.to_degE7(north, 0.0)
        msg = mavlink.MAVLink_global_position_int_message(
            i * 10_000, lat, lon, 0, 1228650, 4208, 0, 0, 0
        )
        view.handle_message(from_vehicle(msg, 3), float(i))
    assert abs(view.vehicles[3].distance_flown_m - 700.0) < 0.1
    assert view.sim_time_s == 20.0
    view.take_events()
    view.handle_message(from_vehicle(mavlink.MAVLink_mission_item_reached_message(0), 3), 3.0)
    assert view.take_events() == [WaypointReached(3, 0, 20.0)]


def test_telemetry_from_an_unannounced_system_is_ignored() -> None:
    view = FleetView(ORIGIN)
    lat, lon = ORIGIN.to_degE7(0.0, 0.0)
    view.handle_message(
        from_vehicle(mavlink.MAVLink_primary_sensor_message(0, lat, lon, 0, 0, 1.0, 250), 9), 0.0
    )
    assert view.take_events() == [] and view.vehicles == {}


def position(sysid: int, time_boot_ms: int, north_m: float = 0.0) -> MAVLinkMessage:
    lat, lon = ORIGIN.to_degE7(north_m, 0.0)
    return from_vehicle(
        mavlink.MAVLink_global_position_int_message(
            time_boot_ms, lat, lon, 0, 1228650, 4208, 0, 0, 0
        ),
        sysid,
    )


def sensor(sysid: int, time_boot_ms: int, fitness: float = 0.0) -> MAVLinkMessage:
    lat, lon = ORIGIN.to_degE7(0.0, 0.0)
    return from_vehicle(
        mavlink.MAVLink_primary_sensor_message(time_boot_ms, lat, lon, 0, 0, fitness, 250), sysid
    )


def test_mission_time_is_the_newest_of_all_the_vehicles_timestamps() -> None:
    # Positions come at 1 Hz, readings at 5 Hz: a decision on the reading at 10.8 s
    # must not be stamped 10.0 s.
    view = FleetView(ORIGIN)
    view.handle_message(heartbeat(1), 0.0)
    view.handle_message(position(1, 10_000), 0.1)
    view.handle_message(sensor(1, 10_800, 0.5), 0.2)
    assert view.sim_time_s == 10.8
    proximity = mavlink.MAVLink_proximity_state_message(
        11_000, 1, 0, 250.0, float("nan"), 300.0, -90.0
    )
    view.handle_message(from_vehicle(proximity, 1), 0.3)
    assert view.sim_time_s == 11.0
    # A reading reordered on the way keeps its own stamp and does not run the clock back.
    view.take_events()
    view.handle_message(sensor(1, 10_600), 0.4)
    (late,) = view.take_events()
    assert late.time_s == 10.6 and view.sim_time_s == 11.0


def test_a_vehicle_clock_staying_behind_is_a_reboot_and_mission_time_runs_on() -> None:
    view = FleetView(ORIGIN)
    view.handle_message(heartbeat(1), 0.0)
    view.handle_message(position(1, 100_000), 1.0)
    view.take_events()
    view.handle_message(position(1, 1_000), 2.0)
    assert view.take_events() == []  # one message behind proves nothing yet
    view.handle_message(position(1, 2_000), 2.0 + REBOOT_CONFIRM_S)
    assert view.take_events() == [VehicleRebooted(1, 2.0 + REBOOT_CONFIRM_S, 100.0, 2.0)]
    assert view.sim_time_s == 100.0
    view.handle_message(position(1, 5_000), 6.0)
    view.handle_message(sensor(1, 5_200), 6.1)
    (reading,) = view.take_events()
    # The vehicle's clock resumes from the mission time at the reboot.
    assert view.sim_time_s == 103.2 and reading.time_s == 103.2


def test_statustext_is_an_event_on_the_vehicles_clock_and_ignored_before_a_heartbeat() -> None:
    view = FleetView(ORIGIN)
    text = mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_WARNING, b"Avoiding", 0, 0)
    view.handle_message(from_vehicle(text, 3), 0.0)  # not heard yet: not a vehicle
    view.handle_message(heartbeat(3), 1.0)
    view.handle_message(position(3, 42_000), 1.1)
    view.take_events()
    view.handle_message(from_vehicle(text, 3), 1.2)
    odd = mavlink.MAVLink_statustext_message(9, b"odd", 0, 0)  # no such MAV_SEVERITY
    view.handle_message(from_vehicle(odd, 3), 1.3)
    assert view.take_events() == [
        StatusText(3, 42.0, mavlink.MAV_SEVERITY_WARNING, "WARNING", "Avoiding"),
        StatusText(3, 42.0, 9, "9", "odd"),
    ]


def test_a_reordered_burst_seconds_behind_is_no_reboot() -> None:
    # A sped-up fleet catching up sends seconds of telemetry at once; jitter shuffles it.
    # The station took the first message 5 s behind for a reboot: the vehicle's clock
    # jumped on and its plan was sent again.
    view = FleetView(ORIGIN)
    view.handle_message(heartbeat(1), 0.0)
    view.take_events()
    for now_s, stamp_ms in [(1.0, 106_000), (1.01, 101_000), (1.02, 103_500), (1.1, 106_200)]:
        view.handle_message(sensor(1, stamp_ms), now_s)
    readings = view.take_events()
    assert [type(e) for e in readings] == [SensorReading] * 4
    assert [r.time_s for r in readings] == [106.0, 106.0, 106.0, 106.2]
    view.handle_message(position(1, 102_000), 1.1 + REBOOT_CONFIRM_S)  # a late straggler
    assert view.take_events() == [] and view.sim_time_s == 106.2


def test_telemetry_keeps_a_vehicle_online_through_lost_heartbeats() -> None:
    # At 1 Hz two heartbeats lost in a row (4 % of the time at 20 % loss each way) made
    # a vehicle whose positions and readings kept coming "lost" for a moment.
    view = FleetView(ORIGIN)
    view.handle_message(heartbeat(1), 10.0)
    view.take_events()
    for now_s in (11.0, 12.0, 13.0, 14.0):
        view.handle_message(position(1, int(now_s * 1000)), now_s)
        view.handle_timer(now_s + 0.5)
    assert view.take_events() == [] and view.online() == [1]
    view.handle_timer(17.0)  # silent for 3 s: lost
    assert view.take_events() == [VehicleLost(1, 17.0)]
    view.handle_message(position(1, 17_500), 17.5)  # telemetry does not find it again
    assert view.online() == []


def test_a_track_of_many_hours_is_thinned_and_never_holds_more_than_its_bound() -> None:
    # A 4-hour soak grew the tracks by 2 MB an hour: one point a second, kept for ever.
    view = FleetView(ORIGIN)
    view.handle_message(heartbeat(1), 0.0)
    hours_s = 3 * MAX_TRACK_POINTS
    for t_s in range(hours_s):
        view.handle_message(position(1, t_s * 1000), t_s / 1000.0)
    track = view.vehicles[1].track
    assert len(track) <= MAX_TRACK_POINTS
    times = [t for t, _, _ in track]
    assert times == sorted(times) and times[0] == 0.0 and times[-1] >= hours_s - 4
    assert max(b - a for a, b in itertools.pairwise(times)) <= 4.0


def test_two_clocks_interleaved_are_no_reboot_and_mission_time_runs_at_their_pace() -> None:
    # Two vehicles answering as system 1, booted 6 s apart: every switch back to the older
    # clock was a new reboot, and each pushed mission time on by 6 s (600 s of mission time
    # in one wall second at 5 Hz each). The older clock never stays behind for
    # REBOOT_CONFIRM_S, so it is no reboot (the clash watch tells two vehicles apart).
    view = FleetView(ORIGIN)
    view.handle_message(heartbeat(1), 0.0)
    view.take_events()
    for k in range(100):
        view.handle_message(position(1, 10_000 + 200 * k), 1.0 + 0.2 * k)
        view.handle_message(position(1, 4_000 + 200 * k), 1.1 + 0.2 * k)
    assert view.take_events() == []
    assert 29.0 <= view.sim_time_s <= 30.0
