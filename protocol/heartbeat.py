"""Heartbeat microservice (https://mavlink.io/en/services/heartbeat.html), both twins.

- ``HeartbeatEmitter`` sends HEARTBEAT at a fixed rate (1 Hz by default). A
  vehicle of this project is ``MAV_TYPE_HELICOPTER`` / ``MAV_AUTOPILOT_GENERIC``
  (the defaults); a GCS uses ``mav_type=MAV_TYPE_GCS, autopilot=MAV_AUTOPILOT_INVALID``.
  The mode and state fields are plain attributes the owner updates.
- ``LinkWatchdog`` tracks every (system, component) heard from by its
  heartbeats. A peer silent for ``timeout_s`` (3 s) is lost: ``PeerLost``;
  its next heartbeat finds it again: ``PeerFound`` (also on first contact).
  An owner that takes any message as a sign of life (``heard``) keeps a
  peer alive through lost heartbeats.
"""

from __future__ import annotations

from dataclasses import dataclass

from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.service import Microservice

DEFAULT_HEARTBEAT_RATE_HZ = 1.0
DEFAULT_PEER_LOST_S = 3.0


class HeartbeatEmitter(Microservice):
    """Sends HEARTBEAT every ``1 / rate_hz`` seconds, the first one at ``start_s``."""

    def __init__(
        self,
        mav_type: int = mavlink.MAV_TYPE_HELICOPTER,
        autopilot: int = mavlink.MAV_AUTOPILOT_GENERIC,
        base_mode: int = 0,
        custom_mode: int = 0,
        system_status: int = mavlink.MAV_STATE_STANDBY,
        *,
        rate_hz: float = DEFAULT_HEARTBEAT_RATE_HZ,
        start_s: float = 0.0,
    ) -> None:
        super().__init__()
        if rate_hz <= 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self.mav_type = mav_type
        self.autopilot = autopilot
        self.base_mode = base_mode
        self.custom_mode = custom_mode
        self.system_status = system_status
        self.period_s = 1.0 / rate_hz
        self._next_s = start_s

    def build(self) -> MAVLinkMessage:
        """The HEARTBEAT this emitter would send now."""
        return mavlink.MAVLink_heartbeat_message(
            self.mav_type,
            self.autopilot,
            self.base_mode,
            self.custom_mode,
            self.system_status,
            3,  # mavlink_version: always 3 on MAVLink 1 and 2
        )

    def send_now(self, now_s: float) -> None:
        """Send a heartbeat at once (e.g. after a mode change) and restart the period."""
        self._send(self.build())
        self._next_s = now_s + self.period_s

    def get_timer(self) -> float | None:
        return self._next_s

    def handle_timer(self, now_s: float) -> None:
        if now_s < self._next_s:
            return
        self._send(self.build())
        self._next_s += self.period_s
        if self._next_s <= now_s:  # fell behind (or first call): no burst of catch-up beats
            self._next_s = now_s + self.period_s


@dataclass(frozen=True)
class PeerFound:
    """A (system, component) sent a heartbeat for the first time, or after being lost."""

    system_id: int
    component_id: int
    mav_type: int
    autopilot: int
    now_s: float


@dataclass(frozen=True)
class PeerLost:
    """No heartbeat from (system, component) for the watchdog's timeout."""

    system_id: int
    component_id: int
    last_heard_s: float
    now_s: float


@dataclass
class PeerState:
    """What the last heartbeat of a peer said, and when it came."""

    system_id: int
    component_id: int
    mav_type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int
    last_heard_s: float
    alive: bool = True


class LinkWatchdog(Microservice):
    """Tracks peers by (sysid, compid) from their heartbeats; lost after ``timeout_s``."""

    def __init__(self, timeout_s: float = DEFAULT_PEER_LOST_S) -> None:
        super().__init__()
        if timeout_s <= 0:
            raise ValueError(f"timeout_s must be positive, got {timeout_s}")
        self.timeout_s = timeout_s
        self.peers: dict[tuple[int, int], PeerState] = {}

    def alive(self) -> list[PeerState]:
        """The peers currently alive, in the order first heard."""
        return [p for p in self.peers.values() if p.alive]

    def is_alive(self, system_id: int, component_id: int = 1) -> bool:
        peer = self.peers.get((system_id, component_id))
        return peer is not None and peer.alive

    def handle_heartbeat(self, msg: MAVLinkMessage, now_s: float) -> None:
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        peer = self.peers.get(key)
        found = peer is None or not peer.alive
        if peer is None:
            peer = self.peers[key] = PeerState(
                key[0], key[1], msg.type, msg.autopilot, msg.base_mode, msg.custom_mode,
                msg.system_status, now_s,
            )  # fmt: skip
        else:
            peer.mav_type = msg.type
            peer.autopilot = msg.autopilot
            peer.base_mode = msg.base_mode
            peer.custom_mode = msg.custom_mode
            peer.system_status = msg.system_status
            peer.last_heard_s = max(peer.last_heard_s, now_s)
            peer.alive = True
        if found:
            self._emit(PeerFound(key[0], key[1], msg.type, msg.autopilot, now_s))

    def heard(self, system_id: int, component_id: int, now_s: float) -> None:
        """Another message of a live peer came: it is alive now (a lost peer stays lost)."""
        peer = self.peers.get((system_id, component_id))
        if peer is not None and peer.alive and now_s > peer.last_heard_s:
            peer.last_heard_s = now_s

    def get_timer(self) -> float | None:
        # Asked after every datagram a GCS receives: one pass, no list.
        oldest: float | None = None
        for peer in self.peers.values():
            if peer.alive and (oldest is None or peer.last_heard_s < oldest):
                oldest = peer.last_heard_s
        return None if oldest is None else oldest + self.timeout_s

    def handle_timer(self, now_s: float) -> None:
        for peer in self.peers.values():
            if peer.alive and now_s - peer.last_heard_s >= self.timeout_s:
                peer.alive = False
                self._emit(PeerLost(peer.system_id, peer.component_id, peer.last_heard_s, now_s))
