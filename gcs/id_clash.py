"""Two vehicles answering as one system id: noticed from what no single vehicle does (pure).

MAVLink names a vehicle by its system id alone, so two vehicles configured with the
same id (two `simfleet up --ids 1`, two autopilots fresh from the factory) reach a
ground station as one vehicle whose telemetry is the two interleaved; QGroundControl
merges them silently. :class:`ClashDetector` is fed the autopilot's (component 1)
receptions of each system, with the address they came from and the station's clock,
and says when a system id is held by more than one vehicle:

- *uids*: two different AUTOPILOT_VERSION ``uid`` (a board's serial number) heard
  within :data:`EVIDENCE_WINDOW_S`. The station asks for AUTOPILOT_VERSION whenever
  the autopilot is heard from a new address (the request goes to every address it is
  heard at, and each vehicle answers), and every :data:`UID_POLL_S` while a clash lasts.
- *jumps*: at least :data:`JUMPS_FOR_CLASH` position reports within the window each
  further from the one before than a Puma flies in the vehicle-clock time between
  them (:data:`MAX_SPEED_MPS`, plus :data:`JUMP_SLACK_M`). One jump alone is a vehicle
  reset (a reboot at its entry point); two vehicles in different places make one at
  every switch between them, whatever addresses they come from (also behind a single
  router).

Interleaved source addresses alone are not a clash: a vehicle with two radios, or heard
both directly and through a relay, is one vehicle on two links (QGroundControl's
multi-link vehicle). A new address is what makes the station ask for uids, and the
addresses the autopilot was heard at in the window are named in the
:class:`SystemIdClash` event. Other components of the system (a companion computer,
1/191, on its own port) and ground stations are never fed here.

A clash lasts while its evidence does: it ends (:class:`SystemIdClashEnded`) when the
window (10 s) holds neither two uids nor two jumps, e.g. 10 s after one of the two
vehicles went away.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from geometry.frames import GeoOrigin
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.node import Address
from protocol.service import Microservice

#: Faster than a Puma flies (its top speed is about 75 m/s), with a strong wind, m/s.
MAX_SPEED_MPS = 100.0
#: Distance two reports may differ by beyond MAX_SPEED_MPS x the time between them, m.
JUMP_SLACK_M = 50.0
#: Evidence counts this long (station clock), and a clash ends when the window holds
#: none, seconds.
EVIDENCE_WINDOW_S = 10.0
#: Position jumps within the window that make a clash.
JUMPS_FOR_CLASH = 2
#: While a clash lasts, the station asks the system for its uid this often, seconds.
UID_POLL_S = 2.0
#: Evidence ageing out is looked for this often (new evidence at once), seconds.
SWEEP_PERIOD_S = 1.0


@dataclass(frozen=True)
class SystemIdClash:
    """Several vehicles answer as system ``system_id``: none is dispatched while it lasts.

    Parameters
    ----------
    system_id : int
        The system id they share.
    now_s : float
        Station clock when noticed, seconds.
    evidence : tuple of str
        What showed it, e.g. ``uids 0x1a01, 0x2b01`` or ``position jumped 1480 m in 1.0 s``.
    addresses : tuple of str
        ``host:port`` the autopilot was heard at within the window.
    """

    system_id: int
    now_s: float
    evidence: tuple[str, ...]
    addresses: tuple[str, ...]


@dataclass(frozen=True)
class SystemIdClashEnded:
    """System ``system_id`` has shown no sign of two vehicles for ``quiet_s`` seconds."""

    system_id: int
    now_s: float
    quiet_s: float


@dataclass
class _System:
    """What the detector keeps of one system id's autopilot."""

    addresses: dict[Address, float] = field(default_factory=dict)
    #: uid -> station time it was last heard.
    uids: dict[int, float] = field(default_factory=dict)
    #: The last position report received: (vehicle time s, north m, east m).
    last_position: tuple[float, float, float] | None = None
    #: Station times of the jumps in the window, and the newest jump's text.
    jumps: deque[float] = field(default_factory=deque)
    jump_text: str = ""
    clash_since_s: float | None = None
    asked_s: float = -math.inf


class ClashDetector:
    """Watches every vehicle system id for two vehicles sharing it (see the module)."""

    def __init__(self) -> None:
        self._systems: dict[int, _System] = {}
        self._events: list[SystemIdClash | SystemIdClashEnded] = []
        #: Systems with new evidence since the last update, and when all are next looked at.
        self._fresh: set[int] = set()
        #: Systems heard at a new address since last asked for uids; systems clashing.
        self._to_ask: set[int] = set()
        self._clashing: set[int] = set()
        self._next_sweep_s = -math.inf

    # -- receptions ---------------------------------------------------------------------
    def heard(self, system_id: int, address: Address, now_s: float) -> None:
        """The autopilot of ``system_id`` was heard from ``address`` at ``now_s``."""
        system = self._system(system_id)
        if address not in system.addresses:
            self._to_ask.add(system_id)
        system.addresses[address] = now_s

    def position(
        self,
        system_id: int,
        address: Address,
        time_boot_s: float,
        north_m: float,
        east_m: float,
        now_s: float,
    ) -> None:
        """A position report stamped ``time_boot_s`` by the vehicle, received at ``now_s``."""
        self.heard(system_id, address, now_s)
        system = self._systems[system_id]
        last = system.last_position
        system.last_position = (time_boot_s, north_m, east_m)
        if last is None:
            return
        dt_s = abs(time_boot_s - last[0])
        moved_m = math.hypot(north_m - last[1], east_m - last[2])
        if moved_m > MAX_SPEED_MPS * dt_s + JUMP_SLACK_M:
            system.jumps.append(now_s)
            system.jump_text = f"position jumped {moved_m:.0f} m in {dt_s:.1f} s"
            self._fresh.add(system_id)

    def uid(self, system_id: int, address: Address, uid: int, now_s: float) -> None:
        """An AUTOPILOT_VERSION of ``system_id`` with board serial ``uid``."""
        self.heard(system_id, address, now_s)
        self._systems[system_id].uids[uid] = now_s
        self._fresh.add(system_id)

    # -- conclusions --------------------------------------------------------------------
    def update(self, now_s: float) -> list[SystemIdClash | SystemIdClashEnded]:
        """Start and end clashes as of ``now_s``; the events raised since the last call.

        A clash starts at the first update after its evidence came; one ends within
        :data:`SWEEP_PERIOD_S` of its evidence ageing out (the station calls this every
        process period, so a fleet of 200 is not looked through each time).
        """
        horizon = now_s - EVIDENCE_WINDOW_S
        if now_s >= self._next_sweep_s:
            self._next_sweep_s = now_s + SWEEP_PERIOD_S
            looked_at = list(self._systems)
        elif self._fresh:
            looked_at = sorted(self._fresh)
        else:
            return []
        self._fresh.clear()
        for system_id in looked_at:
            system = self._systems[system_id]
            while system.jumps and system.jumps[0] < horizon:
                system.jumps.popleft()
            _forget_before(system.uids, horizon)
            _forget_before(system.addresses, horizon)
            evidence = self._evidence(system)
            if evidence and system.clash_since_s is None:
                system.clash_since_s = now_s
                self._clashing.add(system_id)
                addresses = tuple(f"{host}:{port}" for host, port in system.addresses)
                self._events.append(SystemIdClash(system_id, now_s, evidence, addresses))
            elif not evidence and system.clash_since_s is not None:
                system.clash_since_s = None
                self._clashing.discard(system_id)
                self._events.append(SystemIdClashEnded(system_id, now_s, EVIDENCE_WINDOW_S))
        events, self._events = self._events, []
        return events

    def clashing(self, system_id: int) -> bool:
        """Whether a clash of ``system_id`` lasts (as of the last :meth:`update`)."""
        system = self._systems.get(system_id)
        return system is not None and system.clash_since_s is not None

    def uid_questions(self, now_s: float) -> list[int]:
        """The systems to ask for AUTOPILOT_VERSION now (a new address, a clash lasting)."""
        due = sorted(self._to_ask)
        self._to_ask.clear()
        for system_id in sorted(self._clashing):
            if system_id not in due and now_s >= self._systems[system_id].asked_s + UID_POLL_S:
                due.append(system_id)
        for system_id in due:
            self._systems[system_id].asked_s = now_s
        return due

    def _evidence(self, system: _System) -> tuple[str, ...]:
        evidence = []
        if len(system.uids) >= 2:
            evidence.append("uids " + ", ".join(f"{uid:#x}" for uid in sorted(system.uids)))
        if len(system.jumps) >= JUMPS_FOR_CLASH:
            evidence.append(f"{len(system.jumps)} jumps, last: {system.jump_text}")
        return tuple(evidence)

    def _system(self, system_id: int) -> _System:
        system = self._systems.get(system_id)
        if system is None:
            system = self._systems[system_id] = _System()
        return system


def _forget_before(heard_s: dict[Any, float], horizon_s: float) -> None:
    """Drop the entries of ``heard_s`` last heard before ``horizon_s``."""
    for key in [k for k, t in heard_s.items() if t < horizon_s]:
        del heard_s[key]


#: Where a datagram with no source address (an adapter that gives none) counts as from.
NO_ADDRESS: Address = ("", 0)


class ClashWatch(Microservice):
    """Feeds a :class:`ClashDetector` from the station's messages.

    The station sets :attr:`address` to each datagram's source before the node decodes
    it (services see messages, not addresses). Only vehicle autopilots count: component 1
    of a system whose heartbeat is not a ground station's.

    Parameters
    ----------
    origin : GeoOrigin
        The mission's origin: positions are compared in its local frame.
    """

    def __init__(self, origin: GeoOrigin) -> None:
        super().__init__()
        self.origin = origin
        self.detector = ClashDetector()
        self.address: Address | None = None

    def handle_heartbeat(self, msg: MAVLinkMessage, now_s: float) -> None:
        if msg.get_srcComponent() == 1 and msg.type != mavlink.MAV_TYPE_GCS:
            self.detector.heard(msg.get_srcSystem(), self.address or NO_ADDRESS, now_s)

    def handle_global_position_int(self, msg: MAVLinkMessage, now_s: float) -> None:
        if msg.get_srcComponent() == 1:
            north_m, east_m = self.origin.from_degE7(msg.lat, msg.lon)
            self.detector.position(
                msg.get_srcSystem(), self.address or NO_ADDRESS,
                msg.time_boot_ms / 1000.0, north_m, east_m, now_s,
            )  # fmt: skip

    def handle_autopilot_version(self, msg: MAVLinkMessage, now_s: float) -> None:
        if msg.get_srcComponent() == 1:
            self.detector.uid(msg.get_srcSystem(), self.address or NO_ADDRESS, msg.uid, now_s)
