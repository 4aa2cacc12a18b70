"""The ground station: central control of the paper's section 2.5, sans-I/O.

``GroundStation`` is a MAVLink :class:`~protocol.node.Node` (system 255, the
mission planner component) whose services are the GCS heartbeat, the
:class:`~gcs.fleet_view.FleetView` and one mission client per vehicle (one
:class:`~protocol.mission_clients.MissionClientPool` service for them all). Every
``process_period_s`` of its clock it takes what the fleet view saw and what
the mission clients concluded, in the order it arrived (a reached item
number refers to the plan the vehicle held when it sent it), feeds the
search strategy, asks it for each vehicle's plan, and has the dispatcher
upload what changed. Any adapter that pumps a ``Node`` runs it: the asyncio
UDP endpoint for ``gcs serve``, the lockstep network for fast runs.

Every STATUSTEXT a vehicle sends is logged as a ``StatusText`` event (vehicle,
severity, text, mission time) and its warnings shown in the status line.
A station started with :meth:`GroundStation.resume` goes on with a killed run: it
rebuilds the search from the run's log (:mod:`gcs.resume`) and downloads each
vehicle's mission when it hears it, to go on from the item the vehicle flies to.

Two clocks: the node's ``now_s`` (wall time over UDP, simulated time in
lockstep) drives protocol timers and link health; mission time is the
vehicles' own clock as reported in their telemetry, and drives the search
and the time limit.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from gcs.dispatch import Dispatcher
from gcs.fleet_view import (
    FleetView,
    SensorReading,
    StatusText,
    VehicleDiscovered,
    VehicleFound,
    VehicleLost,
    VehicleRebooted,
    WaypointReached,
)
from gcs.id_clash import ClashWatch, SystemIdClash
from gcs.layers import layer_offset_m
from gcs.resume import (
    REACHED,
    UNREACHABLE,
    MissionDownloaded,
    Rebuilt,
    Resumed,
    WaypointDone,
    replay_search,
)
from gcs.search import SearchConfig, TargetEstimate, Waypoint
from gcs.search.strategy import make_strategy
from protocol.commands import CommandClient
from protocol.dialect_module import mavlink
from protocol.heartbeat import HeartbeatEmitter
from protocol.mission_client import MissionClient, Operation, TransferDone
from protocol.mission_clients import MissionClientPool
from protocol.mission_file import MissionPlan
from protocol.mission_items import MissionItem
from protocol.node import Address, Node, signing_counts, signing_text
from protocol.signing import IFLAG_SIGNED, SigningSession

_STX_V2 = mavlink.PROTOCOL_MARKER_V2
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER

EventSink = Callable[[float, Any], None]

#: Node-clock seconds after the first vehicle is heard by which the whole swarm
#: should have spoken; who has not is handed to the strategy as lost.
ROLL_CALL_S = 10.0
#: Why a run ends when signing keeps station and fleet apart: a keyed station that heard
#: only refused vehicles, or an unkeyed one whose vehicles all sign, for ROLL_CALL_S.
SIGNING_MISMATCH = "signing mismatch"

#: Station-clock seconds a vehicle's warning stays in the status line (shown once at least).
WARNING_SHOWN_S = 10.0

#: Vehicle-clock seconds between two checks of a vehicle's progress to its waypoint.
WATCH_PERIOD_S = 1.0

#: A downloaded item this near a planned waypoint is that waypoint, metres (the wire's
#: 1e-7 degree is about a centimetre).
SAME_POINT_M = 1.0
#: ``why`` of a downloaded item that is no waypoint the rebuilt search planned.
HELD = "held"

#: Telemetry the search needs, and nothing else: for fast headless runs the
#: station asks each vehicle (SET_MESSAGE_INTERVAL) to stop the other streams.
#: Hz; 0 stops a stream. PRIMARY_SENSOR (with its position) keeps its 5 Hz.
LEAN_STREAMS_HZ: dict[int, float] = {
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 1.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 0.0,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 0.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 0.0,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: 0.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.0,
    mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR: 0.0,
    # The vehicles also send PROXIMITY_STATE at once on every change of alert
    # (while its rate is above 0), and MISSION_CURRENT on every change of item:
    # that is all the station uses of them.
    mavlink.MAVLINK_MSG_ID_PROXIMITY_STATE: 0.2,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 0.2,
}


class PacketLog(Protocol):
    """Sees every datagram the station receives and sends (``flight.tlog``)."""

    def received(self, data: bytes, now_s: float) -> None: ...

    def sent(self, data: bytes, now_s: float) -> None: ...


@dataclass(frozen=True)
class UploadFailed:
    """A plan upload to a vehicle failed; the dispatcher retries it."""

    system_id: int
    result: str
    waypoints: int


@dataclass(frozen=True)
class PlanSent:
    """A plan went to a vehicle: its waypoints, north/east metres."""

    system_id: int
    waypoints_ne: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class MissionEnded:
    reason: str
    sim_time_s: float


@dataclass(frozen=True)
class SigningRefused:
    """A keyed station refused a system's messages (said once per system)."""

    system_id: int
    reason: str
    """What first refused it: ``unsigned``, ``bad signature`` or ``replayed``."""
    message: str


@dataclass(frozen=True)
class _ClientEvent:
    """An event of the mission client of vehicle ``system_id``, queued in arrival order."""

    system_id: int
    event: Any


class GroundStation(Node):
    """Central control over MAVLink for one mission.

    Parameters
    ----------
    plan : MissionPlan
        The mission as the GCS may know it (no world).
    on_event : callable(t_s, event), optional
        Receives every reading and decision the station acts on, with the
        mission time; the run log writes them to ``events.jsonl``.
    lookahead : int
        Waypoints each vehicle holds, so it never waits idle.
    process_period_s : float
        How often (node clock) the station turns telemetry into decisions.
    stream_rates_hz : mapping of message id to Hz, optional
        Telemetry rates to request from each vehicle on discovery (0 stops a
        stream); None leaves the vehicles' rates alone, as a GCS sharing the
        fleet with other tools should.
    """

    def __init__(
        self,
        plan: MissionPlan,
        *,
        on_event: EventSink | None = None,
        lookahead: int = 2,
        process_period_s: float = 0.05,
        stream_rates_hz: Mapping[int, float] | None = None,
        signing: SigningSession | None = None,
        wall_clock: Callable[[], float] | None = None,
    ) -> None:
        self.plan = plan
        self.fleet = FleetView(plan.origin)
        self.clash_watch = ClashWatch(plan.origin)
        self.commands = CommandClient()
        self.stream_rates_hz = dict(stream_rates_hz or {})
        super().__init__(
            GCS_SYSTEM_ID,
            GCS_COMPONENT_ID,
            [
                HeartbeatEmitter(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0),
                self.fleet,
                self.clash_watch,
                self.commands,
            ],
            signing=signing,
            wall_clock=wall_clock,
        )
        self.expected_ids = tuple(range(1, plan.swarm.size + 1))
        self.config = SearchConfig.from_mission(
            plan.area,
            plan.search,
            self.expected_ids,
            # Where the station will read each vehicle at its start: the mission's start
            # through the wire's degE7 rounding, so that a fleet there is planned alike.
            starts_ne=[
                (v, *plan.origin.from_degE7(*plan.origin.to_degE7(*plan.swarm.start_ne(v))))
                for v in self.expected_ids
            ],
            layers_m=[(v, layer_offset_m(v, plan.swarm.size)) for v in self.expected_ids],
        )
        self.strategy = make_strategy(self.config, np.random.default_rng(plan.search.seed))
        self.dispatcher = Dispatcher()
        #: One mission client per vehicle of the swarm heard, as one service.
        self.missions = MissionClientPool(GCS_SYSTEM_ID, GCS_COMPONENT_ID)
        self.add_service(self.missions)
        self.clients: dict[int, MissionClient] = self.missions.clients
        self.lookahead = lookahead
        self.process_period_s = process_period_s
        self.on_event = on_event or (lambda t_s, event: None)
        self.end_reason: str | None = None
        self.end_sim_time_s: float | None = None
        self._next_process_s: float | None = None
        self._roll_call_s: float | None = None
        self._watched_s: dict[int, float] = {}
        #: Fleet-view and mission-client events in the order they arose, up to the last
        #: client event: a vehicle's MISSION_ACK and its MISSION_ITEM_REACHED may land in
        #: one period, and an item number means the plan the vehicle held when it sent it.
        self._inbox: list[Any] = []
        self.packet_log: PacketLog | None = None
        #: Keyed station: one line per system whose messages it refused, in order.
        self.signing_notices: list[str] = []
        self._notices_shown = 0
        #: Unkeyed station: systems heard sending signed frames (which they alone can check).
        self.signed_systems: dict[int, None] = {}
        self._told_signed = 0
        self._mismatch_since_s: float | None = None
        #: The newest STATUSTEXT of severity WARNING or worse, when it came (station clock),
        #: and whether a status line showed it yet.
        self._warning: tuple[float, StatusText] | None = None
        self._warning_shown = False
        #: Resumed station: mission time the log reached, and whether it downloads each
        #: vehicle's mission when heard (vehicles whose download is under way).
        self._resumed_s = 0.0
        self._resumed = False
        self._downloading: set[int] = set()
        #: Every system id clash so far, as report.json lists them (mission times).
        self.id_clashes: list[dict[str, Any]] = []
        self._clash_records: dict[int, dict[str, Any]] = {}

    # -- node hooks ---------------------------------------------------------------
    def receive_datagram(self, data: bytes, addr: Address | None, now_s: float) -> None:
        if self.packet_log is not None:
            self.packet_log.received(data, now_s)
        if (
            self.signing is None
            and len(data) > 6
            and data[0] == _STX_V2
            and data[2] & IFLAG_SIGNED
            and data[5] not in self.signed_systems
        ):
            self.signed_systems[data[5]] = None
        self.clash_watch.address = addr
        super().receive_datagram(data, addr, now_s)
        self._collect()

    def datagrams_to_send(self, now_s: float | None = None) -> list[tuple[bytes, Address | None]]:
        out = super().datagrams_to_send(now_s)
        if out and self.packet_log is not None:
            when = self.now_s or 0.0
            for data, _ in out:
                self.packet_log.sent(data, when)
        return out

    def get_timer(self) -> float | None:
        deadline = super().get_timer()
        if self._next_process_s is None:
            return deadline
        return self._next_process_s if deadline is None else min(deadline, self._next_process_s)

    def handle_timer(self, now_s: float) -> None:
        super().handle_timer(now_s)
        self._collect()
        if self._next_process_s is None:
            self._next_process_s = now_s
        if now_s >= self._next_process_s:
            self._next_process_s = now_s + self.process_period_s
            self.process(now_s)

    # -- the loop -----------------------------------------------------------------
    @property
    def finished(self) -> bool:
        return self.end_reason is not None

    @property
    def sim_time_s(self) -> float:
        """Mission time: the vehicles' clock, never before the log a resumed station read."""
        return max(self.fleet.sim_time_s, self._resumed_s)

    def resume(self, records: Sequence[Mapping[str, Any]], torn_bytes: int = 0) -> Rebuilt:
        """Rebuild the search of a killed run from its ``events.jsonl`` records.

        Call it before the first datagram. The search is replayed (:mod:`gcs.resume`);
        each vehicle's mission is downloaded when it is heard again, and the plan goes
        on from the item it flies to. A :class:`~gcs.resume.Resumed` event is logged.
        """
        rebuilt = replay_search(records, self.strategy, self.expected_ids)
        self._resumed_s = rebuilt.last_t_s
        self._resumed = True
        self._log(rebuilt.last_t_s, Resumed(rebuilt.records, torn_bytes, rebuilt.plans_diverged))
        return rebuilt

    def process(self, now_s: float) -> None:
        """Turn what arrived into decisions and uploads (node clock ``now_s``)."""
        if self.finished:
            return
        self._collect()
        inbox, self._inbox = self._inbox + self.fleet.take_events(), []
        for item in inbox:
            if isinstance(item, _ClientEvent):
                self._on_client_event(item.system_id, item.event, now_s)
            else:
                self._on_fleet_event(item, now_s)
        if self._roll_call_s is not None and now_s >= self._roll_call_s:
            self._roll_call_s = None
            t = self.sim_time_s
            for sid in self.expected_ids:
                if sid not in self.fleet.vehicles:
                    self._log(t, VehicleLost(sid, now_s))
                    self.strategy.vehicle_lost(sid, t)
        if self.refused_systems or self.signed_systems:
            self._check_signing(now_s)
            if self.finished:
                return
        self._check_clashes(now_s)
        t = self.sim_time_s
        self._watch_progress(t)
        clients = self.clients
        tasked = [
            s
            for s in self.fleet.online()
            if s in clients and s not in self._downloading and not self._clash(s)
        ]
        for sid in tasked:
            plan = self.strategy.next_waypoints(sid, t, self.lookahead)
            self.dispatcher.want(sid, tuple(plan))
        for upload in self.dispatcher.take_uploads(now_s, set(tasked)):
            self._upload(upload.system_id, upload.waypoints, now_s)
        for decision in self.strategy.take_events():
            self._log(decision.now_s, decision)
        self._check_end(t)

    def refusal_notices(self) -> list[str]:
        """``unsigned messages from system 2 refused``: one line per system refused so far."""
        return [
            f"{verdict.value} messages from system {sid} refused"
            for sid, verdict in self.refused_systems.items()
        ]

    def _check_signing(self, now_s: float) -> None:
        """Say once per system what signing keeps apart; end the run if it keeps all apart.

        A keyed station refuses a vehicle's messages (it is not heard, not lost); an
        unkeyed one hears a vehicle that signs, which will obey nothing it is sent.
        """
        if self.signing is not None:
            told = len(self.signing_notices)
            for (sid, verdict), message in list(
                zip(self.refused_systems.items(), self.refusal_notices(), strict=True)
            )[told:]:
                self.signing_notices.append(message)
                self._log(self.sim_time_s, SigningRefused(sid, verdict.value, message))
            apart = not self.fleet.vehicles
        else:
            for sid in list(self.signed_systems)[self._told_signed :]:
                message = (
                    f"system {sid} signs its messages and this station has no key "
                    "(--signing-key-file): it will obey nothing the station sends"
                )
                self.signing_notices.append(message)
                self._log(self.sim_time_s, SigningRefused(sid, "station unkeyed", message))
            self._told_signed = len(self.signed_systems)
            heard = self.fleet.vehicles
            apart = bool(heard) and all(sid in self.signed_systems for sid in heard)
        if not apart:
            self._mismatch_since_s = None
        elif self._mismatch_since_s is None:
            self._mismatch_since_s = now_s
        elif now_s - self._mismatch_since_s >= ROLL_CALL_S:
            self._end(SIGNING_MISMATCH, self.sim_time_s)

    def _clash(self, sid: int) -> bool:
        return self.clash_watch.detector.clashing(sid)

    def _check_clashes(self, now_s: float) -> None:
        """Start and end system id clashes; ask the systems that need it for their uids.

        A clashing vehicle is handed to the strategy as lost (its role and ground go to
        the others) and is sent nothing; when the clash ends it is found again.
        """
        detector = self.clash_watch.detector
        t = self.sim_time_s
        for event in detector.update(now_s):
            self._log(t, event)
            sid = event.system_id
            if isinstance(event, SystemIdClash):
                self._clash_records[sid] = record = {
                    "system_id": sid,
                    "since_s": round(t, 2),
                    "ended_s": None,
                    "evidence": list(event.evidence),
                    "addresses": list(event.addresses),
                }
                self.id_clashes.append(record)
                if sid in self.clients:
                    self.strategy.vehicle_lost(sid, t)
            else:
                self._clash_records.pop(sid)["ended_s"] = round(t, 2)
                if sid in self.clients and sid in self.fleet.online():
                    self.strategy.vehicle_found(sid, t)
        for sid in detector.uid_questions(now_s):
            if sid in self.fleet.vehicles:
                self.commands.send_long(
                    sid, 1, mavlink.MAV_CMD_REQUEST_MESSAGE,
                    (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,), now_s=now_s,
                )  # fmt: skip

    def clash_warnings(self) -> list[str]:
        """``WARNING system id 1 clash: uids 0x..., 0x... (not dispatched)``, one per clash."""
        return [
            f"WARNING system id {sid} clash: {'; '.join(record['evidence'])} (not dispatched)"
            for sid, record in self._clash_records.items()
        ]

    def _collect(self) -> None:
        """Queue the mission clients' events as they arise, behind the fleet view's so far.

        Called after every datagram and timer: one look at the pool of clients, whatever
        the size of the fleet (the fleet view's events wait for the period unless a
        client event needs them ordered before it).
        """
        if not self.missions.has_events:
            return
        self._inbox += self.fleet.take_events()
        self._inbox += [_ClientEvent(sid, event) for sid, event in self.missions.take_events()]

    def _on_client_event(self, sid: int, event: Any, now_s: float) -> None:
        if isinstance(event, TransferDone) and event.operation is Operation.UPLOAD:
            self.dispatcher.upload_done(sid, event.ok, now_s, event.resends)
            if not event.ok:
                self._log(self.sim_time_s, UploadFailed(sid, event.result.name, len(event.items)))
        elif (
            isinstance(event, TransferDone)
            and event.operation is Operation.DOWNLOAD
            and sid in self._downloading
        ):
            self._downloading.discard(sid)
            self._go_on_from(sid, event)

    def _go_on_from(self, sid: int, done: TransferDone) -> None:
        """Take the mission a resumed station downloaded as the one vehicle ``sid`` holds.

        Its items are matched to the rebuilt plan's waypoints (a mission uploaded just
        before the kill may hold others, kept as ``held`` points); those before the
        current item count as reached, so the search goes on from the point the vehicle
        flies to. A failed download leaves the vehicle holding nothing known: it is sent
        its plan.
        """
        t = self.sim_time_s
        items = done.items if done.ok else ()
        planned = self.strategy.plan(sid)
        held: list[Waypoint] = []
        current = 0
        for item in items:
            north_m, east_m = self.plan.origin.to_local(item.x / 1e7, item.y / 1e7)
            match = next(
                (
                    w
                    for w in planned
                    if math.hypot(w.north_m - north_m, w.east_m - east_m) <= SAME_POINT_M
                ),
                None,
            )
            held.append(match or Waypoint(north_m, east_m, item.param2, HELD))
            if item.current:
                current = item.seq
        ne = tuple((w.north_m, w.east_m) for w in held)
        self._log(t, MissionDownloaded(sid, done.result.name, current, ne))
        self.dispatcher.adopt(sid, tuple(held), current)
        if 0 < current <= len(held) and held[current - 1] in planned:
            self._point_done(sid, REACHED, held[current - 1], t)

    def _point_done(self, sid: int, outcome: str, point: Waypoint, t: float) -> None:
        """Tell the search a waypoint was reached or given up, and log it (for a resume)."""
        self._log(t, WaypointDone.of(sid, outcome, point))
        if outcome == REACHED:
            self.strategy.waypoint_reached(sid, point, t)
        else:
            self.strategy.waypoint_unreachable(sid, point, t)

    def _on_fleet_event(self, event: Any, now_s: float) -> None:
        t = self.sim_time_s
        if isinstance(event, SensorReading):
            self._log(event.time_s, event)
            # Whose reading it is cannot be told while two vehicles share the id.
            if event.system_id in self.clients and not self._clash(event.system_id):
                self.strategy.observe_reading(
                    event.system_id, event.time_s, event.north_m, event.east_m, event.fitness
                )
            return
        self._log(t, event)
        if isinstance(event, StatusText):
            if event.severity <= mavlink.MAV_SEVERITY_WARNING:
                self._warning = (now_s, event)
                self._warning_shown = False
        elif isinstance(event, VehicleDiscovered):
            if event.system_id not in self.expected_ids:
                return  # not part of this mission's swarm; watched, never tasked
            self.missions.add(event.system_id)
            for msg_id, rate_hz in self.stream_rates_hz.items():
                interval_us = round(1e6 / rate_hz) if rate_hz > 0 else -1
                self.commands.send_long(
                    event.system_id, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                    (msg_id, interval_us), now_s=now_s,
                )  # fmt: skip
            if self._roll_call_s is None and len(self.clients) == 1:
                self._roll_call_s = now_s + ROLL_CALL_S
            if self._resumed:
                self.missions.download(event.system_id, now_s)
                self._downloading.add(event.system_id)
            self.strategy.vehicle_found(event.system_id, t)
        elif isinstance(event, VehicleLost) and event.system_id in self.clients:
            self.strategy.vehicle_lost(event.system_id, t)
        elif (
            isinstance(event, VehicleFound)
            and event.system_id in self.clients
            and not self._clash(event.system_id)
        ):
            self.strategy.vehicle_found(event.system_id, t)
        elif isinstance(event, VehicleRebooted) and event.system_id in self.clients:
            self.dispatcher.vehicle_rebooted(event.system_id)
        elif isinstance(event, WaypointReached):
            point = self.dispatcher.reached(event.system_id, event.seq)
            if isinstance(point, Waypoint):
                self._point_done(event.system_id, REACHED, point, t)

    def _watch_progress(self, t: float) -> None:
        # Give up on waypoints a vehicle makes no progress to, and tell the strategy.
        # Once per second of a vehicle's clock is plenty (positions come at 1 Hz).
        for sid in self.fleet.online():
            view = self.fleet.vehicles[sid]
            if sid not in self.clients or self._clash(sid):
                continue
            if view.north_m is None or view.east_m is None:
                continue
            time_s = view.time_s or 0.0
            if time_s < self._watched_s.get(sid, -math.inf) + WATCH_PERIOD_S:
                continue
            self._watched_s[sid] = time_s
            alerted = view.port_alert or view.starboard_alert
            given_up = self.dispatcher.watch(sid, view.north_m, view.east_m, alerted, time_s)
            if given_up is None:
                continue
            point, record = given_up
            self._log(t, record)
            if isinstance(point, Waypoint):
                self._point_done(sid, UNREACHABLE, point, t)

    def _upload(self, sid: int, waypoints: tuple[Any, ...], now_s: float) -> None:
        origin = self.plan.origin
        items = []
        for seq, w in enumerate(waypoints):
            lat, lon = origin.to_geodetic(w.north_m, w.east_m)
            items.append(
                MissionItem.waypoint(
                    seq,
                    lat,
                    lon,
                    self.plan.altitude_m + layer_offset_m(sid, self.plan.swarm.size),
                    acceptance_radius_m=w.acceptance_radius_m,
                    current=seq == 0,
                )
            )
        self.missions.upload(sid, items, now_s)
        self._log(self.sim_time_s, PlanSent(sid, tuple((w.north_m, w.east_m) for w in waypoints)))

    def stop(self, reason: str) -> None:
        """End the run now for ``reason`` (the fleet went silent, an operator stopped it)."""
        if not self.finished:
            self._end(reason, self.sim_time_s)

    def _check_end(self, t: float) -> None:
        if self.strategy.done():
            self._end("complete", t)
        elif t >= self.plan.search.time_limit_s:
            self._end("time limit", t)

    def _end(self, reason: str, t: float) -> None:
        self.end_reason = reason
        self.end_sim_time_s = t
        self._log(t, MissionEnded(reason, t))

    def _log(self, t_s: float, event: Any) -> None:
        self.on_event(t_s, event)

    # -- results ------------------------------------------------------------------
    def targets(self) -> list[TargetEstimate]:
        return self.strategy.targets()

    def waypoints_sent_ne(self, sid: int) -> list[tuple[float, float]]:
        """Every distinct waypoint vehicle ``sid`` accepted, in order (north_m, east_m)."""
        return [(w.north_m, w.east_m) for w in self.dispatcher.sent_points(sid)]

    def status_line(self) -> str:
        """One line for the live display: mode, roles, targets, coverage, sim time.

        A keyed station adds its signing counts, and each refusal notice in the
        first line after it arose only; the newest warning a vehicle sent
        (STATUSTEXT, WARNING or worse) is shown for ``WARNING_SHOWN_S``, and in
        one line at least.
        """
        roles = roles_text(self.strategy.roles())
        targets = self.targets()
        pinned = sum(1 for t in targets if t.pinpointed_s is not None)
        notices = self.signing_notices[self._notices_shown :]
        self._notices_shown = len(self.signing_notices)
        return (
            f"t={self.sim_time_s:7.1f}s mode={self.strategy.mode():9s} "
            f"vehicles={len(self.fleet.online())}/{len(self.expected_ids)} roles[{roles}] "
            f"targets={len(targets)} pinpointed={pinned} "
            f"coverage={100 * self.strategy.coverage_fraction():5.1f}%{signing_text([self])}"
            + "".join(f"; {notice}" for notice in notices)
            + "".join(f"; {warning}" for warning in self.clash_warnings())
            + self._warning_text()
        )

    def _warning_text(self) -> str:
        if self._warning is None:
            return ""
        since_s, warning = self._warning
        if self._warning_shown and (self.now_s or 0.0) - since_s >= WARNING_SHOWN_S:
            return ""
        self._warning_shown = True
        return f"; vehicle {warning.system_id} {warning.severity_name}: {warning.text}"

    def report(self, wall_time_s: float) -> dict[str, Any]:
        """The content of ``report.json`` (see DESIGN.md)."""
        sids = sorted(self.fleet.vehicles)
        return {
            "mission": self.plan.name,
            "strategy": self.plan.search.strategy,
            "seed": self.plan.search.seed,
            "vehicles": sids,
            "sim_time_s": round(self.end_sim_time_s or self.sim_time_s, 3),
            "wall_time_s": round(wall_time_s, 3),
            "complete": self.end_reason == "complete",
            "end_reason": self.end_reason,
            "coverage_fraction": round(self.strategy.coverage_fraction(), 4),
            "targets": [
                {
                    "north_m": round(t.north_m, 2),
                    "east_m": round(t.east_m, 2),
                    "first_detected_s": round(t.first_detected_s, 2),
                    "pinpointed_s": None if t.pinpointed_s is None else round(t.pinpointed_s, 2),
                    "best_fitness": round(t.best_fitness, 4),
                    "estimate_sigma_m": _finite(t.estimate_sigma_m),
                    "readings": t.n_readings,
                }
                for t in self.targets()
            ],
            "distance_flown_m": {
                str(s): round(self.fleet.vehicles[s].distance_flown_m, 1) for s in sids
            },
            "waypoints_sent": {str(s): self.dispatcher.waypoints_sent(s) for s in sids},
            "upload_failures": {str(s): self.dispatcher.failures(s) for s in sids},
            "upload_resends": {str(s): self.dispatcher.resends(s) for s in sids},
            "signing": self._signing_report(),
            "signing_notices": list(self.signing_notices),
            "id_clashes": [dict(record) for record in self.id_clashes],
        }

    def _signing_report(self) -> dict[str, Any] | None:
        counts = signing_counts([self])
        if counts is None:
            return None
        refused = {str(sid): verdict.value for sid, verdict in self.refused_systems.items()}
        return {**counts, "refused_systems": refused}


#: Up to this many vehicles the status line lists each one's role; past it, it counts them.
ROLES_LISTED_UP_TO = 8


def roles_text(roles: Mapping[int, str]) -> str:
    """``1:search 2:pinpoint t1`` up to 8 vehicles, else ``search 60, pinpoint 3, lost 1``."""
    if len(roles) <= ROLES_LISTED_UP_TO:
        return " ".join(f"{sid}:{role}" for sid, role in roles.items())
    counts = Counter(role.split(" ")[0] for role in roles.values())
    return ", ".join(f"{role} {n}" for role, n in counts.most_common())


def _finite(value: float) -> float | None:
    return round(value, 2) if math.isfinite(value) else None
