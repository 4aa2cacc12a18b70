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
"""

from __future__ import annotations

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
    """

    def __init__(self, retry_after_s: float = 1.0) -> None:
        self.retry_after_s = retry_after_s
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

    def upload_done(self, system_id: int, ok: bool, now_s: float) -> None:
        """The upload in flight to ``system_id`` ended; ``ok`` if the vehicle accepted it."""
        vehicle = self._vehicle(system_id)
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
