"""The vehicle's ground-station link-loss failsafe (ArduPilot's FS_GCS), sans-I/O.

:class:`GcsFailsafe` is a microservice of the vehicle's node: it watches the
HEARTBEATs of ground stations (``MAV_TYPE_GCS`` only; a companion computer or
another vehicle keeps nothing alive) and, once one was heard, goes into
failsafe when none came for ``timeout_s``: it raises :class:`FailsafeEntered`
and tells the operator (STATUSTEXT, CRITICAL). The next GCS heartbeat ends it:
:class:`FailsafeCleared` and a NOTICE. A vehicle never in contact never fails
safe (``simfleet fly`` and a fleet started before its station), and a timeout
of 0 disables the failsafe. What the vehicle does meanwhile is its
``action`` (:class:`FailsafeAction`); the service only decides when.

Time comes in with each call (``now_s``, the vehicle's clock) and
``time_scale`` says how many of those seconds one second of the stations'
clock is: a station heartbeats at 1 Hz of its own clock, the wall clock over
UDP, so a fleet at speedup 25 waits 25 x ``timeout_s`` simulated seconds.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.service import Microservice

#: ArduPilot's FS_GCS_TIMEOUT default, seconds of the station's clock.
DEFAULT_TIMEOUT_S = 5.0
#: Range of FS_GCS_TIMEOUT_S (0 disables; ArduPilot allows 2..120 s).
TIMEOUT_RANGE_S = (0.0, 120.0)


class FailsafeAction(enum.IntEnum):
    """What a vehicle does once the station is lost (parameter ``FS_GCS_ACTION``)."""

    CONTINUE_MISSION = 0
    """Fly the rest of the uploaded mission, then orbit its last item (the search's
    look-ahead keeps a vehicle working through a short outage)."""
    ORBIT_HERE = 1
    """Orbit where it was when the link was lost."""
    RETURN_TO_ENTRY = 2
    """Fly back to the swarm entry point (where the vehicle started) and orbit there."""


_DOING = {
    FailsafeAction.CONTINUE_MISSION: "continuing mission",
    FailsafeAction.ORBIT_HERE: "orbiting here",
    FailsafeAction.RETURN_TO_ENTRY: "returning to entry",
}


@dataclass(frozen=True)
class FailsafeEntered:
    """No GCS heartbeat since ``last_heard_s`` (vehicle clock): do ``action``."""

    action: FailsafeAction
    last_heard_s: float
    now_s: float


@dataclass(frozen=True)
class FailsafeCleared:
    """A GCS heartbeat came again at ``now_s``: back to the mission at its current item."""

    action: FailsafeAction
    now_s: float


class GcsFailsafe(Microservice):
    """Raises :class:`FailsafeEntered` after ``timeout_s`` without a GCS heartbeat.

    Parameters
    ----------
    timeout_s : float
        Seconds of the station's clock without a GCS heartbeat before the
        failsafe (0: never).
    action : FailsafeAction
        What the vehicle is told to do (reported in the events and the text).
    time_scale : float
        Vehicle-clock seconds per station-clock second (the fleet's speedup over UDP).
    """

    def __init__(
        self,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        action: FailsafeAction = FailsafeAction.CONTINUE_MISSION,
        *,
        time_scale: float = 1.0,
    ) -> None:
        super().__init__()
        self.timeout_s = timeout_s
        self.action = action
        self.time_scale = time_scale
        self.last_heard_s: float | None = None
        """When the last GCS heartbeat came (vehicle clock), None before the first."""
        self.active = False

    def handle_heartbeat(self, msg: MAVLinkMessage, now_s: float) -> None:
        if msg.type != mavlink.MAV_TYPE_GCS:
            return
        self.last_heard_s = now_s
        if self.active:
            self.active = False
            self._send_text("GCS link regained: resuming mission", mavlink.MAV_SEVERITY_NOTICE)
            self._emit(FailsafeCleared(self.action, now_s))

    def get_timer(self) -> float | None:
        if self.active or self.last_heard_s is None or self.timeout_s <= 0:
            return None
        return self.last_heard_s + self.timeout_s * self.time_scale

    def handle_timer(self, now_s: float) -> None:
        deadline = self.get_timer()
        if deadline is None or now_s < deadline:
            return
        assert self.last_heard_s is not None
        self.active = True
        self._send_text(
            f"GCS link lost: failsafe, {_DOING[self.action]}", mavlink.MAV_SEVERITY_CRITICAL
        )
        self._emit(FailsafeEntered(self.action, self.last_heard_s, now_s))
