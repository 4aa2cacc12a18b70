"""The ground station's picture of the fleet, built only from received telemetry.

A sans-I/O microservice: fed decoded messages and the GCS clock, it keeps a
:class:`VehicleView` per vehicle system and raises typed events the search
acts on (a sensor reading, a waypoint reached, a vehicle found or lost).
Vehicle positions come from ``GLOBAL_POSITION_INT`` and sensor readings from
the dialect's ``PRIMARY_SENSOR``, both converted to the mission's local NED
frame through the mission origin the GCS was given; mission time is the
vehicles' own clock (``time_boot_ms``), so a sped-up fleet ends sooner.

Each vehicle's clock is the newest ``time_boot_ms`` of any message it sent (position,
sensor, proximity, attitude, system time), so nothing the station decides on a reading
is stamped before that reading. A clock that runs backwards by more than
:data:`REBOOT_STEP_S`, and stays behind for :data:`REBOOT_CONFIRM_S` of the station's
clock, is a reboot: the view raises :class:`VehicleRebooted` and from then on counts that
vehicle's clock from the fleet's mission time at the reboot, so mission time never
freezes or runs back. (One message far behind is no proof: a jittery link reorders a
burst of telemetry, e.g. a sped-up fleet catching up, by seconds of the vehicle's clock.
While unconfirmed, such messages are stamped with the vehicle's newest time.)

Every STATUSTEXT a vehicle sends (its failsafe, a refused upload, an avoidance
manoeuvre) is a :class:`StatusText` event, stamped with the vehicle's clock; a
long text sent in chunks arrives as one event per chunk.
:data:`REBOOT_STEP_S` is a reboot: the view raises :class:`VehicleRebooted` and from then
on counts that vehicle's clock from the fleet's mission time at the reboot, so mission
time never freezes or runs back. A timestamp of the clock before the reboot that comes
after it (a late datagram, or a second vehicle answering as the same system id, see
:mod:`gcs.id_clash`) keeps that clock's own offset: it is no new reboot, and two clocks
interleaved no longer push mission time on by their difference at every switch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from geometry.frames import GeoOrigin
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.heartbeat import LinkWatchdog, PeerFound, PeerLost
from protocol.service import Microservice

#: A vehicle timestamp this much older than the newest one seen from the same vehicle
#: means it rebooted, seconds; smaller steps back are datagrams reordered on the way.
REBOOT_STEP_S = 2.0
#: Station-clock seconds a vehicle's timestamps must stay that far behind to be a reboot.
REBOOT_CONFIRM_S = 1.0
#: A vehicle's track holds at most this many points: a full one keeps every other point
#: and is thinned from then on (kept whole, four tracks grew by 2 MB a mission hour).
MAX_TRACK_POINTS = 8192


@dataclass(frozen=True)
class VehicleDiscovered:
    system_id: int
    now_s: float


@dataclass(frozen=True)
class VehicleLost:
    system_id: int
    now_s: float


@dataclass(frozen=True)
class VehicleFound:
    system_id: int
    now_s: float


@dataclass(frozen=True)
class VehicleRebooted:
    """A vehicle's clock ran backwards: it restarted (and may have lost its mission).

    Parameters
    ----------
    system_id : int
        The vehicle.
    now_s : float
        GCS clock when noticed, seconds.
    last_time_boot_s, time_boot_s : float
        The vehicle's newest timestamp before, and the one that ran back, seconds.
    """

    system_id: int
    now_s: float
    last_time_boot_s: float
    time_boot_s: float


@dataclass(frozen=True)
class SensorReading:
    """A primary-sensor reading: the scan circle's centre and its fitness."""

    system_id: int
    time_s: float
    north_m: float
    east_m: float
    fitness: float
    scan_radius_m: float


@dataclass(frozen=True)
class WaypointReached:
    system_id: int
    seq: int
    time_s: float


@dataclass(frozen=True)
class StatusText:
    """A vehicle told the operator something (STATUSTEXT).

    Parameters
    ----------
    system_id : int
        The vehicle.
    time_s : float
        Mission time when it came (the vehicle's newest timestamp), seconds.
    severity : int
        MAV_SEVERITY: 0 emergency .. 4 warning, 5 notice, 6 info, 7 debug.
    severity_name : str
        The same without its prefix: ``EMERGENCY`` .. ``DEBUG``.
    text : str
        The text (up to 50 characters).
    """

    system_id: int
    time_s: float
    severity: int
    severity_name: str
    text: str


@dataclass(frozen=True)
class ProximityChanged:
    """An avoidance alert was raised or cleared on a vehicle."""

    system_id: int
    time_s: float
    port_alert: bool
    starboard_alert: bool
    heading_offset_deg: float


@dataclass
class VehicleView:
    """What the GCS knows of one vehicle; ``None`` until first reported.

    ``time_s`` is the vehicle's newest timestamp in mission time; ``time_boot_s`` the
    newest raw one (seconds since its last boot) and ``clock_offset_s`` what turns one into
    the other (non-zero after a reboot).
    """

    system_id: int
    time_s: float | None = None
    time_boot_s: float | None = None
    clock_offset_s: float = 0.0
    #: Station clock when its timestamps fell far behind (a reboot unless they catch up).
    behind_since_s: float | None = None
    #: The clock before the last reboot: its newest timestamp and its offset, seconds.
    previous_clock_s: tuple[float, float] | None = None
    north_m: float | None = None
    east_m: float | None = None
    alt_m: float | None = None
    heading_deg: float | None = None
    ground_speed_mps: float | None = None
    mission_seq: int | None = None
    mission_total: int | None = None
    fitness: float | None = None
    port_alert: bool = False
    starboard_alert: bool = False
    heading_offset_deg: float = 0.0
    distance_flown_m: float = 0.0
    #: (time_s, north_m, east_m) at each position report, for the path plots: one per
    #: ``track_period_s`` times ``track_thinning`` (doubled each time the track is full).
    track: list[tuple[float, float, float]] = field(default_factory=list)
    track_thinning: int = 1


class FleetView(Microservice):
    """Discovers vehicles from their heartbeats and tracks their telemetry.

    Parameters
    ----------
    origin : GeoOrigin
        The mission's origin of the local NED frame.
    track_period_s : float
        Keep one track point per vehicle per this many seconds of vehicle time (twice,
        four times... as many once a track has held ``MAX_TRACK_POINTS``).
    """

    def __init__(self, origin: GeoOrigin, track_period_s: float = 1.0) -> None:
        super().__init__()
        self.origin = origin
        self.track_period_s = track_period_s
        self.vehicles: dict[int, VehicleView] = {}
        #: PRIMARY_SENSOR readings with a NaN, infinite or out-of-range fitness or scan
        #: radius, and PROXIMITY_STATE with a non-finite heading offset, dropped (a
        #: position cannot be either: GLOBAL_POSITION_INT carries integers).
        self.dropped_readings = 0
        # Link health is the protocol's watchdog (lost after 3 s of silence); the view
        # only turns its peer events into vehicle events. Any telemetry of a vehicle
        # counts as hearing it: at 1 Hz, two heartbeats lost in a row (4 % of the
        # time at 20 % loss) made a vehicle streaming at 5 Hz "lost" for a moment.
        self._watchdog = LinkWatchdog()

    @property
    def sim_time_s(self) -> float:
        """Mission time: the latest vehicle clock reported, seconds."""
        times = [v.time_s for v in self.vehicles.values() if v.time_s is not None]
        return max(times, default=0.0)

    def online(self) -> list[int]:
        return sorted(sid for sid in self.vehicles if self._watchdog.is_alive(sid))

    def last_heard_s(self) -> float | None:
        """When (GCS clock) any vehicle was last heard, or None."""
        heard = [
            p.last_heard_s for (sid, _), p in self._watchdog.peers.items() if sid in self.vehicles
        ]
        return max(heard, default=None)

    # -- handlers ---------------------------------------------------------------
    def handle_heartbeat(self, msg: MAVLinkMessage, now_s: float) -> None:
        if msg.type == mavlink.MAV_TYPE_GCS or msg.get_srcComponent() != 1:
            return
        self._watchdog.handle_heartbeat(msg, now_s)
        self._relay_link_events()

    def handle_global_position_int(self, msg: MAVLinkMessage, now_s: float) -> None:
        view = self._known(msg, now_s)
        if view is None:
            return
        time_s = self._clock(view, msg.time_boot_ms, now_s)
        north_m, east_m = self.origin.from_degE7(msg.lat, msg.lon)
        if view.north_m is not None and view.east_m is not None:
            view.distance_flown_m += math.hypot(north_m - view.north_m, east_m - view.east_m)
        view.north_m, view.east_m = north_m, east_m
        view.alt_m = msg.relative_alt / 1000.0
        view.ground_speed_mps = math.hypot(msg.vx, msg.vy) / 100.0
        if msg.hdg != 65535:
            view.heading_deg = msg.hdg / 100.0
        track = view.track
        if not track or time_s - track[-1][0] >= self.track_period_s * view.track_thinning:
            track.append((time_s, north_m, east_m))
            if len(track) >= MAX_TRACK_POINTS:
                # Hours of flight: keep every other point, and from now on half as many.
                del track[1::2]
                view.track_thinning *= 2

    def handle_primary_sensor(self, msg: MAVLinkMessage, now_s: float) -> None:
        view = self._known(msg, now_s)
        if view is None:
            return
        time_s = self._clock(view, msg.time_boot_ms, now_s)
        if not (0.0 <= msg.fitness <= 1.0 and math.isfinite(msg.scan_radius)):
            self.dropped_readings += 1
            return
        north_m, east_m = self.origin.from_degE7(msg.lat, msg.lon)
        view.fitness = msg.fitness
        self._emit(
            SensorReading(
                system_id=view.system_id,
                time_s=time_s,
                north_m=north_m,
                east_m=east_m,
                fitness=float(msg.fitness),
                scan_radius_m=float(msg.scan_radius),
            )
        )

    def handle_proximity_state(self, msg: MAVLinkMessage, now_s: float) -> None:
        view = self._known(msg, now_s)
        if view is None:
            return
        time_s = self._clock(view, msg.time_boot_ms, now_s)
        if not math.isfinite(msg.heading_offset):
            self.dropped_readings += 1
            return
        port, starboard = bool(msg.port_alert), bool(msg.starboard_alert)
        changed = (port, starboard) != (view.port_alert, view.starboard_alert)
        view.port_alert, view.starboard_alert = port, starboard
        view.heading_offset_deg = float(msg.heading_offset)
        if changed:
            self._emit(
                ProximityChanged(
                    view.system_id,
                    time_s,
                    port,
                    starboard,
                    view.heading_offset_deg,
                )
            )

    def handle_statustext(self, msg: MAVLinkMessage, now_s: float) -> None:
        view = self._known(msg, now_s)
        if view is None:
            return
        text = msg.text
        if isinstance(text, bytes | bytearray):
            text = text.decode("ascii", "replace")
        severity = int(msg.severity)
        known = mavlink.enums["MAV_SEVERITY"].get(severity)
        name = known.name.removeprefix("MAV_SEVERITY_") if known else str(severity)
        self._emit(
            StatusText(view.system_id, view.time_s or 0.0, severity, name, text.rstrip("\x00"))
        )

    def handle_attitude(self, msg: MAVLinkMessage, now_s: float) -> None:
        self._clock_only(msg, now_s)

    def handle_local_position_ned(self, msg: MAVLinkMessage, now_s: float) -> None:
        self._clock_only(msg, now_s)

    def handle_system_time(self, msg: MAVLinkMessage, now_s: float) -> None:
        self._clock_only(msg, now_s)

    def handle_mission_current(self, msg: MAVLinkMessage, now_s: float) -> None:
        view = self._known(msg, now_s)
        if view is not None:
            view.mission_seq = msg.seq
            view.mission_total = msg.total

    def handle_mission_item_reached(self, msg: MAVLinkMessage, now_s: float) -> None:
        view = self._known(msg, now_s)
        if view is not None:
            self._emit(WaypointReached(view.system_id, msg.seq, view.time_s or 0.0))

    # -- the vehicles' clocks ---------------------------------------------------
    def _clock_only(self, msg: MAVLinkMessage, now_s: float) -> None:
        view = self._known(msg, now_s)
        if view is not None:
            self._clock(view, msg.time_boot_ms, now_s)

    def _clock(self, view: VehicleView, time_boot_ms: int, now_s: float) -> float:
        """Mission time of a vehicle timestamp; advances the vehicle's clock, notes a reboot."""
        time_boot_s = time_boot_ms / 1000.0
        last_s = view.time_boot_s
        previous = view.previous_clock_s
        if (
            previous is not None
            and last_s is not None
            and time_boot_s > last_s + REBOOT_STEP_S
            and time_boot_s >= previous[0] - REBOOT_STEP_S
        ):
            # The clock before the reboot: mission time on that clock's offset.
            view.previous_clock_s = (max(previous[0], time_boot_s), previous[1])
            time_s = time_boot_s + previous[1]
            view.time_s = max(time_s, view.time_s or 0.0)
            return time_s
        if last_s is not None and time_boot_s < last_s - REBOOT_STEP_S:
            if view.behind_since_s is None:
                view.behind_since_s = now_s
            if now_s - view.behind_since_s < REBOOT_CONFIRM_S:
                return view.time_s or 0.0  # reordered, or a reboot not yet sure
            # Restarted: its clock resumes from the fleet's mission time, so no decision
            # is stamped before one already taken.
            view.behind_since_s = None
            view.previous_clock_s = (last_s, view.clock_offset_s)
            view.clock_offset_s = self.sim_time_s - time_boot_s
            self._emit(VehicleRebooted(view.system_id, now_s, last_s, time_boot_s))
            view.time_boot_s = time_boot_s
        else:
            view.behind_since_s = None
            if last_s is None or time_boot_s > last_s:
                view.time_boot_s = time_boot_s
        time_s = time_boot_s + view.clock_offset_s
        view.time_s = max(time_s, view.time_s or 0.0)
        return time_s

    # -- link health ------------------------------------------------------------
    def get_timer(self) -> float | None:
        return self._watchdog.get_timer()

    def handle_timer(self, now_s: float) -> None:
        self._watchdog.handle_timer(now_s)
        self._relay_link_events()

    def _relay_link_events(self) -> None:
        for event in self._watchdog.take_events():
            sid = event.system_id
            if isinstance(event, PeerFound):
                if sid in self.vehicles:
                    self._emit(VehicleFound(sid, event.now_s))
                else:
                    self.vehicles[sid] = VehicleView(system_id=sid)
                    self._emit(VehicleDiscovered(sid, event.now_s))
            elif isinstance(event, PeerLost):
                self._emit(VehicleLost(sid, event.now_s))

    def heard_s(self, system_id: int) -> float | None:
        """When (GCS clock) vehicle ``system_id`` was last heard (heartbeat or telemetry)."""
        peer = self._watchdog.peers.get((system_id, 1))
        return None if peer is None else peer.last_heard_s

    def _known(self, msg: MAVLinkMessage, now_s: float) -> VehicleView | None:
        """The view of the vehicle that sent ``msg``; telemetry before a heartbeat is ignored."""
        if msg.get_srcComponent() != 1:
            return None
        view = self.vehicles.get(msg.get_srcSystem())
        if view is not None:
            self._watchdog.heard(view.system_id, 1, now_s)
        return view
