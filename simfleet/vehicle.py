"""One simulated Puma as a MAVLink 2 system: the thin shell around the pure core.

A :class:`MavlinkVehicle` is a :class:`~protocol.node.Node` (system ``i``,
component 1, the autopilot) hosting the protocol package's microservices:
heartbeat (``MAV_TYPE_HELICOPTER``, ``MAV_AUTOPILOT_GENERIC``), commands,
parameters, mission transfer and a telemetry scheduler. It reads the
simulated vehicle through the :class:`~simfleet.sim.Fleet` that hosts it and
hands mission changes back to it; it owns no socket and no clock, so the
same vehicle runs over UDP and in lockstep. Its ``now_s`` is simulated time
(``time_boot_ms`` is simulated time since the fleet started).

Waypoint altitudes are held near the trim altitude: the model is
linearised about trim at the mission altitude, so an item's altitude is
clamped to within ``ALTITUDE_BAND_M`` of it (a MAVSDK example's 10 m would
otherwise send a 1228 m Puma into the ground). The vehicle climbs or
descends to an item's altitude at its climb rate (``CLIMB_RATE_MPS``), so
what has to stay small, velocity and attitude, does.

The vehicle keeps flying when its station goes quiet: :mod:`simfleet.failsafe`
decides when the link is lost (``FS_GCS_TIMEOUT_S``), and the vehicle does
what ``FS_GCS_ACTION`` says: keep flying its mission, orbit where it is, or
fly back to the swarm entry point, which is where it started (its start pose
in the swarm, also reported as HOME_POSITION), and orbit there. The next GCS
heartbeat sends it on with its mission from the current item. It tells the
operator by STATUSTEXT when the failsafe starts and ends and when an
avoidance manoeuvre starts (at most one per ``AVOIDANCE_TEXT_INTERVAL_S``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

from geometry.frames import GeoOrigin
from protocol.commands import DEFAULT_CAPABILITIES, AutopilotInfo, CommandServer
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.heartbeat import HeartbeatEmitter
from protocol.mission_file import ACCEPTANCE_RADIUS_RANGE_M, SCAN_RADIUS_RANGE_M
from protocol.mission_items import MissionItem
from protocol.mission_server import CurrentChanged, MissionCleared, MissionReplaced, MissionServer
from protocol.node import Node
from protocol.params import ParamServer, ParamStore
from protocol.streams import MAX_RATE_HZ, StreamScheduler
from simfleet.failsafe import (
    DEFAULT_TIMEOUT_S,
    TIMEOUT_RANGE_S,
    FailsafeAction,
    FailsafeCleared,
    FailsafeEntered,
    GcsFailsafe,
)
from simfleet.flight_control import PidGains
from simfleet.guidance import Waypoint
from simfleet.sim import Fleet, Telemetry, VehicleConfig

m = mavlink

#: Waypoint altitudes are clamped to the mission altitude +- this (metres): room
#: for the station's altitude layers (:mod:`gcs.layers`, up to +-165 m).
ALTITUDE_BAND_M = 200.0
#: Range of the CLIMB_RATE_MPS parameter, m/s. A climb's w, pitch and controls
#: grow with the rate: at 3 m/s the tail rotor (countering the collective's
#: torque) needs 1.9 deg of its 2.9 deg authority, leaving room for a turn;
#: at 5 m/s every control saturates and the altitude loop diverges.
CLIMB_RATE_RANGE_MPS = (0.5, 3.0)
#: Vehicle-clock seconds between two STATUSTEXTs about avoidance manoeuvres starting:
#: alerts come and go many times as vehicles pass each other in a crowded area.
AVOIDANCE_TEXT_INTERVAL_S = 30.0

#: Default telemetry rates (Hz), the fleet issue's list.
DEFAULT_RATES_HZ: dict[int, float] = {
    m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    m.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0,
    m.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    m.MAVLINK_MSG_ID_VFR_HUD: 10.0,
    m.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    m.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    m.MAVLINK_MSG_ID_HOME_POSITION: 1.0,
    m.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    m.MAVLINK_MSG_ID_PRIMARY_SENSOR: 5.0,
    m.MAVLINK_MSG_ID_PROXIMITY_STATE: 5.0,
    m.MAVLINK_MSG_ID_DISTANCE_SENSOR: 5.0,
}


#: The two forward sensors as DISTANCE_SENSOR ids and orientations: the port
#: sector spans -60..0 deg off the nose, starboard 0..60 deg, nearest 45-deg step.
_DISTANCE_SENSORS = (
    (0, m.MAV_SENSOR_ROTATION_YAW_315),
    (1, m.MAV_SENSOR_ROTATION_YAW_45),
)


_GPI = m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
_LPN = m.MAVLINK_MSG_ID_LOCAL_POSITION_NED
_ATT = m.MAVLINK_MSG_ID_ATTITUDE
_VFR = m.MAVLINK_MSG_ID_VFR_HUD
#: Messages stamped with the time they are sent at (position extrapolated to it).
_KINEMATIC = frozenset({_GPI, _LPN, _ATT, _VFR, m.MAVLINK_MSG_ID_SYSTEM_TIME})
_SENSOR_FOV_RAD = math.radians(60.0)
_SENSOR_VFOV_RAD = math.radians(10.0)

_ConfigChange = Callable[[VehicleConfig, float], VehicleConfig]


@dataclass(frozen=True)
class VehicleSite:
    """Where the vehicle's frame is: the mission origin (home) and cruise altitude."""

    origin: GeoOrigin
    altitude_m: float


class _Telemetry(StreamScheduler):
    """The stream scheduler, building (possibly several) messages per due id."""

    def __init__(
        self, build_all: Callable[[int, float], list[MAVLinkMessage]], phase: float = 0.0
    ) -> None:
        super().__init__(DEFAULT_RATES_HZ, phase=phase)
        self._build_all = build_all

    def handle_timer(self, now_s: float) -> None:
        for msg_id in self.due(now_s):
            for msg in self._build_all(msg_id, now_s):
                self._send(msg)

    def send_now(self, msg_id: int, now_s: float) -> None:
        """Send ``msg_id`` at once, off schedule (an alert changed)."""
        if self.rate_hz(msg_id) > 0:
            for msg in self._build_all(msg_id, now_s):
                self._send(msg)

    def send_text(self, text: str, severity: int) -> None:
        """Send a STATUSTEXT at once: the vehicle's own notices (an avoidance manoeuvre)."""
        self._send_text(text, severity)


class MavlinkVehicle(Node):
    """Vehicle ``index`` of ``fleet`` as MAVLink system ``system_id`` (``index + 1``).

    Parameters
    ----------
    fleet : Fleet
        The simulation hosting the vehicle; :meth:`after_step` must be
        called after each of its steps with the step's results.
    index : int
        The vehicle's index in the fleet (0-based).
    site : VehicleSite
        Mission origin and cruise altitude.
    stream_phase : float, optional
        0..1: each telemetry stream starts this fraction of its interval in.
    uid : int, optional
        The AUTOPILOT_VERSION ``uid`` (a board's serial number; default the system id).
        Two vehicles answering as one system id tell themselves apart by it.
    """

    def __init__(
        self,
        fleet: Fleet,
        index: int,
        site: VehicleSite,
        system_id: int | None = None,
        *,
        stream_phase: float = 0.0,
        uid: int | None = None,
    ) -> None:
        self.fleet = fleet
        self.index = index
        self.site = site
        system_id = index + 1 if system_id is None else system_id
        self.heartbeat = HeartbeatEmitter(
            m.MAV_TYPE_HELICOPTER,
            m.MAV_AUTOPILOT_GENERIC,
            m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | m.MAV_MODE_FLAG_AUTO_ENABLED
            | m.MAV_MODE_FLAG_SAFETY_ARMED,
            0,
            m.MAV_STATE_ACTIVE,
        )
        self.mission = MissionServer(system_id, 1, current_interval_s=None)
        self.failsafe = GcsFailsafe()
        # Each stream's first message comes stream_phase (0..1) of its interval in: a host
        # staggers a big fleet so its telemetry is spread over the period.
        self.telemetry_streams = _Telemetry(self._build, phase=stream_phase)
        self.params = ParamStore()
        self._declare_params()
        param_server = ParamServer(self.params)
        self.commands = CommandServer(
            AutopilotInfo(
                DEFAULT_CAPABILITIES | param_server.capabilities,
                uid=system_id if uid is None else uid,
            ),
            streams=self.telemetry_streams,
            set_mission_current=self.mission.do_set_mission_current,
            providers={m.MAVLINK_MSG_ID_HOME_POSITION: lambda _req, _now: self._home()},
        )
        super().__init__(
            system_id,
            1,
            [
                self.heartbeat,
                self.failsafe,
                self.commands,
                param_server,
                self.mission,
                self.telemetry_streams,
            ],
        )
        self._state: Telemetry = fleet.telemetry(index)
        self._alerts = (False, False)
        self._avoiding = False
        self._avoidance_text_s = -math.inf
        # The swarm entry point: where the vehicle started (its slot at the mission's entry).
        self.entry_ne_m = (self._state.north_m, self._state.east_m)
        #: The orbit centre flown while the failsafe holds the vehicle off its mission.
        self.held_at_ne_m: tuple[float, float] | None = None
        self._kinematics: tuple[float, Telemetry, float, float, float, int] | None = None
        origin = site.origin
        # Degrees of latitude and longitude are linear in metres from the origin
        # (GeoOrigin.to_geodetic); its radii, computed once.
        meridian_m, parallel_m = origin._radii_m
        self._geo = (origin.lat_deg, origin.lon_deg, meridian_m, parallel_m)

    # -- the simulation's side -------------------------------------------------------
    def after_step(self, state: Telemetry, reached: list[int]) -> None:
        """Take the vehicle's state after a fleet step and the route items it reached."""
        self._state = state
        now_s = state.time_s
        self.now_s = now_s
        for seq in reached:
            self.mission.item_reached(seq)
            if seq + 1 < len(self.mission.items):
                self.mission.set_current(seq + 1)
            else:
                self.mission.set_mission_state(m.MISSION_STATE_COMPLETE)
        alerts = (state.proximity.port_alert, state.proximity.starboard_alert)
        if alerts != self._alerts:
            self._alerts = alerts
            self.telemetry_streams.send_now(m.MAVLINK_MSG_ID_PROXIMITY_STATE, now_s)
            self.telemetry_streams.send_now(m.MAVLINK_MSG_ID_DISTANCE_SENSOR, now_s)
        offset_rad = state.proximity.heading_offset_rad
        avoiding = offset_rad != 0.0
        if avoiding != self._avoiding:
            self._avoiding = avoiding
            if avoiding and now_s >= self._avoidance_text_s + AVOIDANCE_TEXT_INTERVAL_S:
                self._avoidance_text_s = now_s
                side = "starboard" if offset_rad > 0.0 else "port"
                self.telemetry_streams.send_text(
                    f"Avoiding obstacle: turning {side}", m.MAV_SEVERITY_WARNING
                )
        self._apply_events()

    def _apply_events(self) -> None:
        if self.failsafe.has_events:
            self._apply_failsafe_events()
        for event in self.mission.take_events():
            if isinstance(event, MissionReplaced):
                route = [self._waypoint(item) for item in event.items]
                self.fleet.set_route(self.index, route, event.current)
                self.mission.set_mission_state(m.MISSION_STATE_ACTIVE)
            elif isinstance(event, MissionCleared):
                self.fleet.set_route(self.index, [], 0)
            elif isinstance(event, CurrentChanged):
                self.fleet.set_current(self.index, event.seq)
                self.mission.set_mission_state(m.MISSION_STATE_ACTIVE)
            if self.held_at_ne_m is not None:
                # A mission changed while the station is lost waits for its return.
                self.fleet.hold(self.index, *self.held_at_ne_m)
                self.mission.set_mission_state(m.MISSION_STATE_PAUSED)

    def _apply_failsafe_events(self) -> None:
        for event in self.failsafe.take_events():
            if isinstance(event, FailsafeEntered):
                self.heartbeat.system_status = m.MAV_STATE_CRITICAL
                if event.action is FailsafeAction.ORBIT_HERE:
                    self.held_at_ne_m = (self._state.north_m, self._state.east_m)
                elif event.action is FailsafeAction.RETURN_TO_ENTRY:
                    self.held_at_ne_m = self.entry_ne_m
                if self.held_at_ne_m is not None:
                    self.fleet.hold(self.index, *self.held_at_ne_m)
                    self.mission.set_mission_state(m.MISSION_STATE_PAUSED)
            elif isinstance(event, FailsafeCleared):
                self.heartbeat.system_status = m.MAV_STATE_ACTIVE
                if self.held_at_ne_m is not None:
                    self.held_at_ne_m = None
                    self.fleet.resume(self.index)
                    route, current = self.fleet.route(self.index)
                    self.mission.set_mission_state(
                        m.MISSION_STATE_ACTIVE if current < len(route) else m.MISSION_STATE_COMPLETE
                    )

    def receive_datagram(self, data: bytes, addr: tuple[str, int] | None, now_s: float) -> None:
        super().receive_datagram(data, addr, now_s)
        # A mission change takes effect before the next step, as on a real autopilot.
        self._apply_events()

    def _waypoint(self, item: MissionItem) -> Waypoint:
        north_m, east_m = self.site.origin.from_degE7(item.x, item.y)
        band = ALTITUDE_BAND_M
        altitude_m = min(max(item.z, self.site.altitude_m - band), self.site.altitude_m + band)
        return Waypoint(
            north_m,
            east_m,
            altitude_m=altitude_m,
            acceptance_radius_m=item.param2 if item.param2 > 0 else None,
        )

    # -- parameters --------------------------------------------------------------
    def _declare_params(self) -> None:
        config = self.fleet.config(self.index)
        loops = {"ALT": "altitude", "U": "surge", "V": "sway", "YAW": "yaw"}
        for short, loop in loops.items():
            gains: PidGains = getattr(config.gains, loop)
            for term in ("kp", "ki", "kd"):
                default = getattr(gains, term)
                self.params.add(
                    f"PID_{short}_{term.upper()}",
                    default,
                    min_value=0.0,
                    max_value=max(10.0 * default, 1e-3),
                    on_change=self._gain_setter(loop, term),
                    description=f"{loop} loop {term}",
                )
        settings: tuple[tuple[str, float, float, float, _ConfigChange, str], ...] = (
            ("WP_RADIUS_M", config.acceptance_radius_m, *ACCEPTANCE_RADIUS_RANGE_M,
             lambda c, v: dataclasses.replace(c, acceptance_radius_m=v), "metres"),
            ("PRX_RANGE_M", config.proximity_range_m, 0.0, 2000.0,
             lambda c, v: dataclasses.replace(c, proximity_range_m=v), "metres"),
            ("SCAN_RADIUS_M", config.scan_radius_m, *SCAN_RADIUS_RANGE_M,
             lambda c, v: dataclasses.replace(c, scan_radius_m=v), "metres"),
            ("CLIMB_RATE_MPS", config.climb_rate_mps, *CLIMB_RATE_RANGE_MPS,
             lambda c, v: dataclasses.replace(c, climb_rate_mps=v),
             "climb and descent rate to a new altitude, m/s"),
        )  # fmt: skip
        for name, value, low, high, change, description in settings:
            self.params.add(
                name,
                value,
                min_value=low,
                max_value=high,
                on_change=self._config_setter(change),
                description=description,
            )
        self.params.add(
            "FS_GCS_TIMEOUT_S",
            DEFAULT_TIMEOUT_S,
            min_value=TIMEOUT_RANGE_S[0],
            max_value=TIMEOUT_RANGE_S[1],
            on_change=self._failsafe_timeout_setter,
            description="seconds without a GCS heartbeat before the failsafe (0: never)",
        )
        self.params.add(
            "FS_GCS_ACTION",
            int(FailsafeAction.CONTINUE_MISSION),
            min_value=min(FailsafeAction),
            max_value=max(FailsafeAction),
            on_change=self._failsafe_action_setter,
            description="on GCS loss: 0 fly the mission, 1 orbit here, 2 back to entry",
            integral=True,
        )
        for name, msg_id in (
            ("SR_POSITION_HZ", m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT),
            ("SR_ATTITUDE_HZ", m.MAVLINK_MSG_ID_ATTITUDE),
            ("SR_SENSOR_HZ", m.MAVLINK_MSG_ID_PRIMARY_SENSOR),
            ("SR_PROXIMITY_HZ", m.MAVLINK_MSG_ID_PROXIMITY_STATE),
        ):
            self.params.add(
                name,
                DEFAULT_RATES_HZ[msg_id],
                min_value=0.0,
                max_value=MAX_RATE_HZ,
                on_change=self._rate_setter(msg_id),
                description="stream rate, Hz (0 stops it)",
            )

    def _gain_setter(self, loop: str, term: str) -> Callable[[str, float], None]:
        def apply(_name: str, value: float) -> None:
            config = self.fleet.config(self.index)
            old: PidGains = getattr(config.gains, loop)
            gains = dataclasses.replace(
                config.gains, **{loop: dataclasses.replace(old, **{term: float(value)})}
            )
            self.fleet.set_config(self.index, dataclasses.replace(config, gains=gains))

        return apply

    def _config_setter(self, change: _ConfigChange) -> Callable[[str, float], None]:
        def apply(_name: str, value: float) -> None:
            self.fleet.set_config(self.index, change(self.fleet.config(self.index), float(value)))

        return apply

    def _failsafe_timeout_setter(self, _name: str, value: float) -> None:
        self.failsafe.timeout_s = float(value)

    def _failsafe_action_setter(self, _name: str, value: float) -> None:
        self.failsafe.action = FailsafeAction(int(value))

    def _rate_setter(self, msg_id: int) -> Callable[[str, float], None]:
        def apply(_name: str, value: float) -> None:
            self.telemetry_streams.set_rate_hz(msg_id, float(value), self.now_s or 0.0)
            if msg_id == m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
                self.telemetry_streams.set_rate_hz(
                    m.MAVLINK_MSG_ID_LOCAL_POSITION_NED, float(value), self.now_s or 0.0
                )
            if msg_id == m.MAVLINK_MSG_ID_PROXIMITY_STATE:
                self.telemetry_streams.set_rate_hz(
                    m.MAVLINK_MSG_ID_DISTANCE_SENSOR, float(value), self.now_s or 0.0
                )

        return apply

    # -- telemetry ---------------------------------------------------------------
    def _build(self, msg_id: int, now_s: float) -> list[MAVLinkMessage]:
        """The message(s) of ``msg_id`` at ``now_s`` (a fleet sends about 65 a second each)."""
        s = self._state
        if msg_id in _KINEMATIC:
            # Position and time extrapolated from the last step at the ground velocity, so
            # 10 Hz telemetry moves smoothly between 5 Hz control steps. The four 10 Hz
            # messages are due together: the extrapolation is done once per time.
            k = self._kinematics
            if k is None or k[0] != now_s or k[1] is not s:
                lag_s = now_s - s.time_s if now_s > s.time_s else 0.0
                k = self._kinematics = (
                    now_s,
                    s,
                    s.north_m + s.velocity_north_mps * lag_s,
                    s.east_m + s.velocity_east_mps * lag_s,
                    -(s.down_m + s.velocity_down_mps * lag_s),
                    time_boot_ms(now_s),
                )
            _, _, north_m, east_m, alt_m, t_ms = k
            if msg_id == _GPI:
                lat, lon = self._to_degE7(north_m, east_m)
                alt_mm = round(alt_m * 1000)
                return [m.MAVLink_global_position_int_message(
                    t_ms, lat, lon, alt_mm, alt_mm,
                    _cm(s.velocity_north_mps), _cm(s.velocity_east_mps), _cm(s.velocity_down_mps),
                    round(math.degrees(s.psi_rad) % 360.0 * 100) % 36000,
                )]  # fmt: skip
            if msg_id == _LPN:
                return [m.MAVLink_local_position_ned_message(
                    t_ms, north_m, east_m, -alt_m,
                    s.velocity_north_mps, s.velocity_east_mps, s.velocity_down_mps,
                )]  # fmt: skip
            if msg_id == _ATT:
                return [m.MAVLink_attitude_message(
                    t_ms, s.phi_rad, s.theta_rad, s.psi_rad, s.p_radps, s.q_radps, s.r_radps
                )]  # fmt: skip
            if msg_id == _VFR:
                ground_mps = math.hypot(s.velocity_north_mps, s.velocity_east_mps)
                return [m.MAVLink_vfr_hud_message(
                    s.u_mps, ground_mps, round(math.degrees(s.psi_rad)) % 360, 50, alt_m,
                    -s.velocity_down_mps,
                )]  # fmt: skip
            return [m.MAVLink_system_time_message(0, t_ms)]
        if msg_id == m.MAVLINK_MSG_ID_SYS_STATUS:
            # No battery is simulated: voltage UINT16_MAX, current and remaining -1 ("not sent").
            return [m.MAVLink_sys_status_message(0, 0, 0, 0, 0xFFFF, -1, -1, 0, 0, 0, 0, 0, 0)]
        if msg_id == m.MAVLINK_MSG_ID_MISSION_CURRENT:
            return [self.mission.mission_current_message()]
        if msg_id == m.MAVLINK_MSG_ID_HOME_POSITION:
            return [self._home()]
        if msg_id == m.MAVLINK_MSG_ID_PRIMARY_SENSOR:
            # The reading as taken at the step: fitness belongs to that exact position.
            lat, lon = self._to_degE7(s.north_m, s.east_m)
            return [m.MAVLink_primary_sensor_message(
                time_boot_ms(s.time_s), lat, lon, s.north_m, s.east_m, s.fitness,
                self.fleet.config(self.index).scan_radius_m,
            )]  # fmt: skip
        if msg_id == m.MAVLINK_MSG_ID_PROXIMITY_STATE:
            p = s.proximity
            return [m.MAVLink_proximity_state_message(
                time_boot_ms(s.time_s), int(p.port_alert), int(p.starboard_alert),
                math.nan if p.port_range_m is None else p.port_range_m,
                math.nan if p.starboard_range_m is None else p.starboard_range_m,
                self.fleet.config(self.index).proximity_range_m,
                math.degrees(p.heading_offset_rad),
            )]  # fmt: skip
        if msg_id == m.MAVLINK_MSG_ID_DISTANCE_SENSOR:
            p = s.proximity
            # The fields are uint16 centimetres: a range beyond 655.34 m is sent as that
            # (max + 1 cm must still fit, for "clear"), and min never exceeds max.
            max_cm = min(round(self.fleet.config(self.index).proximity_range_m * 100), 65534)
            min_cm = min(1, max_cm)
            t_ms = time_boot_ms(s.time_s)
            out = []
            for (sensor_id, orientation), range_m in zip(
                _DISTANCE_SENSORS, (p.port_range_m, p.starboard_range_m), strict=True
            ):
                # Nothing in range reads as max + 1 cm, the convention for "clear".
                current_cm = max_cm + 1 if range_m is None else min(round(range_m * 100), max_cm)
                out.append(m.MAVLink_distance_sensor_message(
                    t_ms, min_cm, max_cm, current_cm,
                    m.MAV_DISTANCE_SENSOR_RADAR, sensor_id, orientation, 255,
                    _SENSOR_FOV_RAD, _SENSOR_VFOV_RAD,
                ))  # fmt: skip
            return out
        return []

    def _to_degE7(self, north_m: float, east_m: float) -> tuple[int, int]:
        """``site.origin.to_degE7`` with the origin's radii computed once."""
        lat0, lon0, meridian_m, parallel_m = self._geo
        return (
            round((lat0 + math.degrees(north_m / meridian_m)) * 1e7),
            round((lon0 + math.degrees(east_m / parallel_m)) * 1e7),
        )

    def _home(self) -> MAVLinkMessage:
        """HOME_POSITION: where the vehicle started (the entry it returns to), on the ground
        of the mission origin (altitude 0)."""
        north_m, east_m = self.entry_ne_m
        lat, lon = self._to_degE7(north_m, east_m)
        return m.MAVLink_home_position_message(
            lat, lon, 0, north_m, east_m, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
        )


def time_boot_ms(time_s: float) -> int:
    """MAVLink's ``time_boot_ms`` for ``time_s`` seconds since boot: rounded to the
    millisecond (150.8 s is 150800, not 150799) and wrapped at 2**32 (49.7 days)."""
    return round(time_s * 1000.0) & 0xFFFFFFFF


def _cm(value_mps: float) -> int:
    return max(-32768, min(32767, round(value_mps * 100)))
