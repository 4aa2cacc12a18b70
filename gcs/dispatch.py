"""Which plan each vehicle should hold, and when to upload it (pure).

The vehicle always holds a short mission of a few waypoints (the look-ahead),
so it never waits idle while the GCS thinks: when it reaches item ``k``, the
GCS uploads what is left after ``k`` topped up with fresh points from the
strategy, and the vehicle turns to the new item 0, which is the point it
was already flying to. A role change replaces the plan outright. Points are
compared by identity: the strategy hands out each waypoint object once.

Uploads are serialised per vehicle: while one is in flight a newer plan
waits, and only the newest waiting plan is sent. A failed upload is retried
after ``retry_after_s``; failures are reported, never fatal. Item numbers in
reached events index the mission the vehicle acknowledged last, so events
that arrive while an upload is in flight still name the right point, and a
point reached is never sent again.

A watchdog on waypoint progress (:meth:`Dispatcher.watch`) gives up on the point a
vehicle is flying to when it has come no nearer for ``stall_s`` seconds of its clock,
or for ``alert_stall_s`` once its avoidance was alerted near the point (a point inside
an obstacle keeps a vehicle circling it for ever): the point counts as passed, and the
caller tells the strategy, which plans elsewhere.
"""

from __future__ import annotations

import math
from collections.abc import Container
from dataclasses import dataclass, field
from typing import Protocol


class WaypointLike(Protocol):
    @property
    def north_m(self) -> float: ...

    @property
    def east_m(self) -> float: ...

    @property
    def acceptance_radius_m(self) -> float: ...


@dataclass(frozen=True)
class Upload:
    """Send ``waypoints`` to vehicle ``system_id`` as its whole mission."""

    system_id: int
    waypoints: tuple[WaypointLike, ...]


@dataclass(frozen=True)
class WaypointAbandoned:
    """The vehicle made no progress to the waypoint it was flying to: the GCS gave up on it.

    Parameters
    ----------
    system_id : int
        The vehicle.
    north_m, east_m : float
        The waypoint, metres.
    closest_m : float
        The nearest the vehicle came to it, metres.
    stalled_s : float
        Vehicle-clock seconds since it last came nearer.
    reason : str
        ``"no progress"`` or ``"avoidance alerts near it"``.
    """

    system_id: int
    north_m: float
    east_m: float
    closest_m: float
    stalled_s: float
    reason: str


@dataclass
class _Progress:
    """The watchdog's record of the point a vehicle is flying to."""

    point: WaypointLike
    closest_m: float
    #: Distance at the last progress, and when (vehicle clock).
    mark_m: float
    mark_s: float
    alerted_near: bool = False


@dataclass
class _Vehicle:
    #: The plan as the vehicle acknowledged it: its item numbers index this.
    mission: tuple[WaypointLike, ...] = ()
    in_flight: tuple[WaypointLike, ...] | None = None
    waiting: tuple[WaypointLike, ...] | None = None
    retry_at_s: float | None = None
    #: Points reached, by identity; the objects are kept so identities stay unique.
    passed: dict[int, WaypointLike] = field(default_factory=dict)
    sent: dict[int, WaypointLike] = field(default_factory=dict)
    failures: int = 0
    resends: int = 0
    progress: _Progress | None = None

    def strip_passed(self, plan: tuple[WaypointLike, ...]) -> tuple[WaypointLike, ...]:
        """Drop the leading points of ``plan`` up to the last one already reached."""
        last = max((i for i, w in enumerate(plan) if id(w) in self.passed), default=-1)
        return plan[last + 1 :]


class Dispatcher:
    """Per-vehicle plan bookkeeping between the strategy and the mission client.

    Parameters
    ----------
    retry_after_s : float
        Delay before re-sending a plan whose upload failed, seconds.
    stall_s : float
        Give up on a waypoint the vehicle has come no nearer to (by `progress_m`) for
        this long, vehicle-clock seconds; long enough for a U-turn (45 s at the
        vehicle's turn-rate limit) and an ordinary avoidance manoeuvre.
    alert_stall_s : float
        The same once the vehicle's avoidance was alerted within `alert_near_m` of the
        point since its last progress.
    progress_m : float
        Coming this much nearer than at the last progress counts as progress, metres.
    alert_near_m : float
        An avoidance alert this near the point counts, metres.
    """

    def __init__(
        self,
        retry_after_s: float = 1.0,
        *,
        stall_s: float = 120.0,
        alert_stall_s: float = 60.0,
        progress_m: float = 50.0,
        alert_near_m: float = 1000.0,
    ) -> None:
        self.retry_after_s = retry_after_s
        self.stall_s = stall_s
        self.alert_stall_s = alert_stall_s
        self.progress_m = progress_m
        self.alert_near_m = alert_near_m
        self._vehicles: dict[int, _Vehicle] = {}

    def held(self, system_id: int) -> tuple[WaypointLike, ...]:
        """The plan the vehicle acknowledged last, less the points it has reached."""
        vehicle = self._vehicle(system_id)
        return vehicle.strip_passed(vehicle.mission)

    def newest(self, system_id: int) -> tuple[WaypointLike, ...]:
        """The newest plan for the vehicle: waiting, else in flight, else held."""
        vehicle = self._vehicle(system_id)
        for plan in (vehicle.waiting, vehicle.in_flight):
            if plan is not None:
                return vehicle.strip_passed(plan)
        return vehicle.strip_passed(vehicle.mission)

    def waypoints_sent(self, system_id: int) -> int:
        """Distinct waypoints delivered to the vehicle so far."""
        return len(self._vehicle(system_id).sent)

    def sent_points(self, system_id: int) -> list[WaypointLike]:
        """The distinct waypoints delivered to the vehicle, in the order first delivered."""
        return list(self._vehicle(system_id).sent.values())

    def failures(self, system_id: int) -> int:
        return self._vehicle(system_id).failures

    def resends(self, system_id: int) -> int:
        """Messages of uploads to the vehicle sent again (a lossy link's price)."""
        return self._vehicle(system_id).resends

    # -- what the GCS wants -------------------------------------------------------
    def want(self, system_id: int, plan: tuple[WaypointLike, ...]) -> None:
        """Make ``plan`` the vehicle's next mission, unless it holds or awaits it already."""
        vehicle = self._vehicle(system_id)
        plan = vehicle.strip_passed(plan)
        if not _same(plan, self.newest(system_id)):
            vehicle.waiting = plan

    def reached(self, system_id: int, seq: int) -> WaypointLike | None:
        """The vehicle reports item ``seq`` of the mission it holds reached: which point."""
        vehicle = self._vehicle(system_id)
        if not 0 <= seq < len(vehicle.mission):
            return None
        point = vehicle.mission[seq]
        vehicle.passed[id(point)] = point
        return point

    def vehicle_rebooted(self, system_id: int) -> None:
        """The vehicle restarted and may hold no mission: send it the newest plan again.

        Item numbers it reports from now on index no mission until the next upload is
        acknowledged.
        """
        vehicle = self._vehicle(system_id)
        newest = self.newest(system_id)
        vehicle.mission = ()
        if vehicle.in_flight is None:
            vehicle.waiting = newest

    def adopt(self, system_id: int, mission: tuple[WaypointLike, ...], current_seq: int) -> None:
        """The vehicle holds ``mission`` and flies to item ``current_seq`` (a restarted
        station read it back): the items before that count as reached."""
        vehicle = self._vehicle(system_id)
        vehicle.mission = mission
        vehicle.sent.update((id(w), w) for w in mission)
        vehicle.passed.update((id(w), w) for w in mission[:current_seq])

    def watch(
        self, system_id: int, north_m: float, east_m: float, alerted: bool, time_s: float
    ) -> tuple[WaypointLike, WaypointAbandoned] | None:
        """Check the vehicle's progress to the point it is flying to; give up if it stalled.

        Parameters
        ----------
        system_id : int
            The vehicle.
        north_m, east_m : float
            Its position, metres.
        alerted : bool
            Whether its avoidance is alerted now.
        time_s : float
            Its clock, seconds.

        Returns
        -------
        (point, WaypointAbandoned) or None
            The point given up (from now on it counts as passed) and the record, or None.
        """
        vehicle = self._vehicle(system_id)
        held = vehicle.strip_passed(vehicle.mission)
        if not held:
            vehicle.progress = None
            return None
        point = held[0]
        distance_m = math.hypot(point.north_m - north_m, point.east_m - east_m)
        progress = vehicle.progress
        if progress is None or progress.point is not point:
            vehicle.progress = _Progress(point, distance_m, distance_m, time_s)
            return None
        progress.closest_m = min(progress.closest_m, distance_m)
        if distance_m < progress.mark_m - self.progress_m:
            progress.mark_m, progress.mark_s = distance_m, time_s
            progress.alerted_near = False
        if alerted and distance_m <= self.alert_near_m:
            progress.alerted_near = True
        stalled_s = time_s - progress.mark_s
        if stalled_s >= self.stall_s:
            reason = "no progress"
        elif progress.alerted_near and stalled_s >= self.alert_stall_s:
            reason = "avoidance alerts near it"
        else:
            return None
        vehicle.passed[id(point)] = point
        vehicle.progress = None
        return point, WaypointAbandoned(
            system_id, point.north_m, point.east_m, progress.closest_m, stalled_s, reason
        )

    # -- the mission client's side ----------------------------------------------
    def take_uploads(self, now_s: float, reachable: Container[int]) -> list[Upload]:
        """Plans to send now to the ``reachable`` vehicles: at most one in flight each.

        A lost vehicle's plan waits (and is replaced by the strategy's) until it is back.
        """
        uploads = []
        for system_id, vehicle in self._vehicles.items():
            if vehicle.in_flight is not None or vehicle.waiting is None:
                continue
            if system_id not in reachable:
                continue
            if vehicle.retry_at_s is not None and now_s < vehicle.retry_at_s:
                continue
            vehicle.in_flight = vehicle.strip_passed(vehicle.waiting)
            vehicle.waiting = None
            vehicle.retry_at_s = None
            uploads.append(Upload(system_id, vehicle.in_flight))
        return uploads

    def upload_done(self, system_id: int, ok: bool, now_s: float, resends: int = 0) -> None:
        """The upload in flight to ``system_id`` ended; ``ok`` if the vehicle accepted it,
        after ``resends`` messages sent again."""
        vehicle = self._vehicle(system_id)
        vehicle.resends += resends
        sent = vehicle.in_flight
        if sent is None:
            return
        vehicle.in_flight = None
        if ok:
            vehicle.sent.update((id(w), w) for w in sent)
            vehicle.mission = sent
            if len(vehicle.strip_passed(sent)) != len(sent) and vehicle.waiting is None:
                # The vehicle reached points of its old plan during the transfer: its new
                # item 0 is already behind it.
                vehicle.waiting = vehicle.strip_passed(sent)
        else:
            vehicle.failures += 1
            vehicle.retry_at_s = now_s + self.retry_after_s
            if vehicle.waiting is None:
                vehicle.waiting = sent

    def _vehicle(self, system_id: int) -> _Vehicle:
        return self._vehicles.setdefault(system_id, _Vehicle())


def _same(a: tuple[WaypointLike, ...], b: tuple[WaypointLike, ...]) -> bool:
    return len(a) == len(b) and all(x is y for x, y in zip(a, b, strict=True))
