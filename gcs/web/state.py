"""The operator's picture as JSON: what the ground station knows, never the truth.

:func:`station_state` builds the ``/api/state`` snapshot from a running
:class:`~gcs.station.GroundStation` (its fleet view, search and dispatcher);
:func:`snapshot` is the one place the snapshot's fields are laid out, so the
replay (:mod:`gcs.replay`) builds the same document from a log. Positions are
local NED metres from the mission origin (and geodetic degrees), times are
seconds: ``mission_time_s`` on the vehicles' clock, ``last_heard_s`` the age
of a vehicle's last heartbeat on the GCS clock.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from gcs.fleet_view import VehicleView
from gcs.station import GroundStation
from geometry.frames import GeoOrigin
from protocol.mission_file import Area

#: How many of the newest ``events.jsonl`` records a snapshot carries.
EVENTS_KEPT = 50

#: Event kinds the page's feed lists (the rest, readings and plans, are too many).
FEED_KINDS = frozenset(
    {
        "Detection",
        "DetectionConfirmed",
        "DetectionRejected",
        "DetectionMerged",
        "TargetQueued",
        "Pinpointed",
        "RoleChange",
        "UploadFailed",
        "VehicleLost",
        "VehicleFound",
        "VehicleDiscovered",
        "EnteredArea",
        "AreaExhausted",
        "Resumed",
        "MissionEnded",
        "StatusText",
    }
)


@dataclass(frozen=True)
class VehicleFacts:
    """What a snapshot says of one vehicle besides its telemetry."""

    online: bool
    last_heard_s: float | None
    role: str
    waypoints_ne: Sequence[tuple[float, float]]


@dataclass(frozen=True)
class TargetFacts:
    """One target estimate: centre and 1-sigma error, metres; detection time, seconds."""

    north_m: float
    east_m: float
    sigma_m: float
    pinpointed: bool
    first_detected_s: float


def snapshot(
    *,
    mission: str,
    mission_time_s: float,
    mode: str,
    coverage_fraction: float,
    complete: bool,
    origin: GeoOrigin,
    area: Area,
    vehicles: Iterable[tuple[VehicleView, VehicleFacts]],
    targets: Iterable[TargetFacts],
    events: Iterable[Mapping[str, Any]],
) -> dict[str, Any]:
    """The ``/api/state`` document (see the README for every field and unit)."""
    return {
        "mission": mission,
        "mission_time_s": _r(mission_time_s, 3),
        "mode": mode,
        "coverage_fraction": _r(coverage_fraction, 4),
        "complete": complete,
        "vehicles": [_vehicle(view, facts, origin) for view, facts in vehicles],
        "targets": [
            {
                "north_m": _r(t.north_m, 2),
                "east_m": _r(t.east_m, 2),
                "sigma_m": _r(t.sigma_m, 2),
                "pinpointed": t.pinpointed,
                "first_detected_s": _r(t.first_detected_s, 2),
            }
            for t in targets
        ],
        "area": {"north_m": list(area.north_m), "east_m": list(area.east_m)},
        "events": list(events),
    }


def station_state(station: GroundStation, events: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """The snapshot of a running station; ``events`` are the newest event records."""
    plan = station.plan
    strategy = station.strategy
    roles = strategy.roles()
    now_s = station.now_s
    online = set(station.fleet.online())
    vehicles = []
    for sid, view in sorted(station.fleet.vehicles.items()):
        heard = station.fleet.heard_s(sid)
        facts = VehicleFacts(
            online=sid in online,
            last_heard_s=None if heard is None or now_s is None else max(0.0, now_s - heard),
            role=roles.get(sid, "watched"),
            waypoints_ne=[(w.north_m, w.east_m) for w in station.dispatcher.held(sid)],
        )
        vehicles.append((view, facts))
    return snapshot(
        mission=plan.name,
        mission_time_s=station.sim_time_s,
        mode=strategy.mode(),
        coverage_fraction=strategy.coverage_fraction(),
        complete=station.end_reason == "complete",
        origin=plan.origin,
        area=plan.area,
        vehicles=vehicles,
        targets=[
            TargetFacts(
                north_m=t.north_m,
                east_m=t.east_m,
                sigma_m=t.estimate_sigma_m,
                pinpointed=t.pinpointed_s is not None,
                first_detected_s=t.first_detected_s,
            )
            for t in strategy.targets()
        ],
        events=events,
    )


def _vehicle(view: VehicleView, facts: VehicleFacts, origin: GeoOrigin) -> dict[str, Any]:
    lat_deg = lon_deg = None
    if view.north_m is not None and view.east_m is not None:
        lat_deg, lon_deg = origin.to_geodetic(view.north_m, view.east_m)
    alert = {
        (True, True): "both",
        (True, False): "port",
        (False, True): "starboard",
        (False, False): None,
    }[(view.port_alert, view.starboard_alert)]
    return {
        "system_id": view.system_id,
        "online": facts.online,
        "last_heard_s": _r(facts.last_heard_s, 2),
        "lat_deg": _r(lat_deg, 7),
        "lon_deg": _r(lon_deg, 7),
        "north_m": _r(view.north_m, 2),
        "east_m": _r(view.east_m, 2),
        "alt_m": _r(view.alt_m, 2),
        "heading_deg": _r(view.heading_deg, 2),
        "speed_mps": _r(view.ground_speed_mps, 2),
        "role": facts.role,
        "mission_item": view.mission_seq,
        "waypoints": [{"north_m": _r(n, 2), "east_m": _r(e, 2)} for n, e in facts.waypoints_ne],
        "alert": alert,
    }


def _r(value: float | None, digits: int) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return round(float(value), digits)
