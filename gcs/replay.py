"""``gcs replay RUN_DIR``: a finished (or killed) run, rebuilt from its logs for the view.

The vehicles come from ``flight.tlog``: every packet the station received,
decoded again and fed, at its logged time, to a fresh
:class:`~gcs.fleet_view.FleetView` (the same code the live station runs);
the search's side (roles, plans, target estimates, the searched ground, the
feed) comes from ``events.jsonl``. A snapshot (:func:`gcs.web.state.snapshot`,
the live view's document) is taken at every ``sample_s`` of mission time,
holding every packet and event up to that time. ``truth.json``, where the
folder has one (a ``gcs run``), is served apart and marked as truth.

A torn log (a run killed mid-write) is replayed up to the tear, and says so.
"""

from __future__ import annotations

import bisect
import json
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcs.fleet_view import FleetView, VehicleView
from gcs.run_folder import MISSION_COPY
from gcs.run_log import read_events
from gcs.searched_ground import SearchedGround
from gcs.station import GCS_COMPONENT_ID, GCS_SYSTEM_ID
from gcs.tlog import TLOG_NAME, read_tlog
from gcs.web.state import (
    EVENTS_KEPT,
    FEED_KINDS,
    TargetFacts,
    VehicleFacts,
    snapshot,
)
from protocol.codec import Codec
from protocol.mission_file import MissionFileError, MissionPlan, load_plan

#: Mission seconds between two snapshots of a replay.
SAMPLE_S = 1.0


class ReplayError(Exception):
    """The folder cannot be replayed (reported on one line)."""


@dataclass
class _Search:
    """The search's side at some mission time, rebuilt from ``events.jsonl``."""

    plan: MissionPlan
    roles: dict[int, str]
    entered: set[int] = field(default_factory=set)
    plans: dict[int, list[tuple[float, float]]] = field(default_factory=dict)
    targets: dict[int, TargetFacts] = field(default_factory=dict)
    ended: str | None = None

    def apply(self, record: Mapping[str, Any]) -> None:
        kind = record["kind"]
        if kind == "RoleChange":
            self.roles[record["vehicle_id"]] = record["new_role"]
        elif kind == "EnteredArea":
            self.entered.add(record["vehicle_id"])
        elif kind == "PlanSent":
            self.plans[record["system_id"]] = [(n, e) for n, e in record["waypoints_ne"]]
        elif kind == "WaypointReached":
            held = self.plans.get(record["system_id"], [])
            del held[: record["seq"] + 1]
        elif kind == "Detection":
            search = self.plan.search
            self.targets[record["target_id"]] = TargetFacts(
                north_m=record["north_m"],
                east_m=record["east_m"],
                sigma_m=search.scan_radius_m + search.target_radius_m,
                pinpointed=False,
                first_detected_s=record["now_s"],
            )
        elif kind in ("DetectionRejected", "DetectionMerged"):
            self.targets.pop(record["target_id"], None)
        elif kind in ("EstimateUpdate", "Pinpointed") and record["target_id"] in self.targets:
            known = self.targets[record["target_id"]]
            self.targets[record["target_id"]] = TargetFacts(
                north_m=record["north_m"],
                east_m=record["east_m"],
                sigma_m=record["sigma_m"] if record["sigma_m"] is not None else known.sigma_m,
                pinpointed=known.pinpointed or kind == "Pinpointed",
                first_detected_s=known.first_detected_s,
            )
        elif kind == "MissionEnded":
            self.ended = record["reason"]

    def role(self, sid: int) -> str:
        role = self.roles.get(sid, "watched")
        return "migrate" if role == "search" and sid not in self.entered else role

    def mode(self) -> str:
        """As the strategy reports it (``SwarmSearch.mode``), from what the log shows."""
        if self.ended == "complete":
            return "complete"
        if any(not t.pinpointed for t in self.targets.values()):
            return "pinpoint"
        alive = [s for s, r in self.roles.items() if r != "lost"]
        if any(s not in self.entered for s in alive):
            return "migration"
        return "search"


class Replay:
    """A run folder rebuilt for the view: snapshots by mission time, tracks, ground, feed.

    Parameters
    ----------
    run_dir : Path
        The run folder (``flight.tlog``, ``events.jsonl``, ``mission.yaml``;
        ``truth.json`` optional).
    sample_s : float
        Mission seconds between two snapshots.
    """

    replay = True

    def __init__(self, run_dir: Path, sample_s: float = SAMPLE_S) -> None:
        self.run_dir = run_dir
        self.plan = _load_plan(run_dir)
        tlog = run_dir / TLOG_NAME
        if not tlog.is_file():
            raise ReplayError(f"{run_dir}: no {TLOG_NAME} (not a run folder?)")
        records, self.torn = read_tlog(tlog.read_bytes())
        if not records:
            raise ReplayError(f"{tlog}: no whole packet in the log")
        try:
            events = read_events(run_dir / "events.jsonl")
        except ValueError as exc:
            raise ReplayError(str(exc)) from None
        self.truth = _read_truth(run_dir / "truth.json")
        search = self.plan.search
        self._ground = SearchedGround(self.plan.area, search.scan_radius_m)
        self._feed: list[dict[str, Any]] = []
        self._times: list[float] = []
        self._states: list[bytes] = []
        self._build(records, events, sample_s)
        self.start_s = self._times[0]
        self.end_s = self._times[-1]

    # -- building ---------------------------------------------------------------------
    def _build(
        self, records: list[tuple[float, bytes]], events: list[dict[str, Any]], sample_s: float
    ) -> None:
        plan = self.plan
        fleet = FleetView(plan.origin)
        codec = Codec(GCS_SYSTEM_ID, GCS_COMPONENT_ID)
        state = _Search(plan, dict.fromkeys(range(1, plan.swarm.size + 1), "search"))
        recent: deque[dict[str, Any]] = deque(maxlen=EVENTS_KEPT)
        next_event = 0
        next_sample_s = 0.0
        now_s = records[0][0]

        def sample() -> None:
            nonlocal next_event
            t = fleet.sim_time_s
            while next_event < len(events) and events[next_event]["t_s"] <= next_sample_s:
                record = events[next_event]
                next_event += 1
                state.apply(record)
                recent.append(record)
                if record["kind"] == "SensorReading":
                    self._ground.mark(
                        record["time_s"], record["north_m"], record["east_m"],
                        record["scan_radius_m"],
                    )  # fmt: skip
                elif record["kind"] in FEED_KINDS:
                    self._feed.append(record)
            self._times.append(t)
            self._states.append(json.dumps(self._snapshot(fleet, state, recent, now_s)).encode())

        for stamp_s, packet in records:
            msgs = codec.decode_datagram(packet)
            times = [m.time_boot_ms / 1000.0 for m in msgs if hasattr(m, "time_boot_ms")]
            while times and max(times) > next_sample_s:
                sample()
                next_sample_s += sample_s
            now_s = stamp_s
            deadline = fleet.get_timer()
            if deadline is not None and deadline <= now_s:
                fleet.handle_timer(now_s)
            for msg in msgs:
                if msg.get_srcSystem() != GCS_SYSTEM_ID:
                    fleet.handle_message(msg, now_s)
            fleet.take_events()
        sample()
        self._tracks = {
            str(sid): [[round(t, 1), round(n, 1), round(e, 1)] for t, n, e in view.track]
            for sid, view in sorted(fleet.vehicles.items())
        }
        self.torn_at_s = fleet.sim_time_s

    def _snapshot(
        self, fleet: FleetView, search: _Search, recent: deque[dict[str, Any]], now_s: float
    ) -> dict[str, Any]:
        online = set(fleet.online())
        vehicles: list[tuple[VehicleView, VehicleFacts]] = []
        for sid, view in sorted(fleet.vehicles.items()):
            heard = fleet.heard_s(sid)
            facts = VehicleFacts(
                online=sid in online,
                last_heard_s=None if heard is None else max(0.0, now_s - heard),
                role=search.role(sid),
                waypoints_ne=list(search.plans.get(sid, [])),
            )
            vehicles.append((_copy(view), facts))
        t = fleet.sim_time_s
        return snapshot(
            mission=self.plan.name,
            mission_time_s=t,
            mode=search.mode(),
            coverage_fraction=float(self._ground.searched(t).mean()),
            complete=search.ended == "complete",
            origin=self.plan.origin,
            area=self.plan.area,
            vehicles=vehicles,
            targets=list(search.targets.values()),
            events=list(recent),
        )

    # -- the server's side --------------------------------------------------------------
    def info(self) -> bytes:
        return json.dumps(
            {
                "replay": True,
                "start_s": self.start_s,
                "end_s": self.end_s,
                "torn": self.torn,
                "torn_at_s": self.torn_at_s,
                "truth": self.truth,
            }
        ).encode()

    def state(self, t_s: float | None = None) -> bytes:
        """The snapshot at mission time ``t_s`` (the last one taken by then; None: the end)."""
        if t_s is None or not math.isfinite(t_s):
            return self._states[-1]
        return self._states[max(0, bisect.bisect_right(self._times, t_s) - 1)]

    def ground(self) -> bytes:
        return json.dumps(self._ground.to_json()).encode()

    def feed(self, t_s: float | None = None) -> bytes:
        return json.dumps([r for r in self._feed if t_s is None or r["t_s"] <= t_s]).encode()

    def tracks(self) -> bytes:
        return json.dumps(self._tracks).encode()

    def summary(self) -> str:
        """One line for the terminal: what is being replayed."""
        line = (
            f"{self.plan.name}: {len(self._states)} snapshots, "
            f"t={self.start_s:.0f}..{self.end_s:.0f} s"
        )
        if self.torn:
            line += f" (log torn at t={self.torn_at_s:.1f} s: replayed up to there)"
        return line


def _copy(view: VehicleView) -> VehicleView:
    """The telemetry fields of a view as they are now (the track is not needed)."""
    return VehicleView(
        system_id=view.system_id,
        time_s=view.time_s,
        north_m=view.north_m,
        east_m=view.east_m,
        alt_m=view.alt_m,
        heading_deg=view.heading_deg,
        ground_speed_mps=view.ground_speed_mps,
        mission_seq=view.mission_seq,
        mission_total=view.mission_total,
        port_alert=view.port_alert,
        starboard_alert=view.starboard_alert,
    )


def _load_plan(run_dir: Path) -> MissionPlan:
    if not run_dir.is_dir():
        raise ReplayError(f"{run_dir}: no such run folder")
    # A campaign's run folders share the campaign folder's copy.
    for path in (run_dir / MISSION_COPY, run_dir.parent.parent / MISSION_COPY):
        if path.is_file():
            try:
                return load_plan(str(path))
            except MissionFileError as exc:
                raise ReplayError(str(exc)) from None
    raise ReplayError(f"{run_dir}: no {MISSION_COPY} (the mission the run flew)")


def _read_truth(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    truth = json.loads(path.read_text())
    return {"targets": truth.get("targets", []), "obstacles": truth.get("obstacles", [])}
