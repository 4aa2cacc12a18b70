"""The run folder: report.json, events.jsonl, flight.tlog, paths.png and the exports.

The fleet writes truth.json; :mod:`gcs.exports` the plans, paths.geojson and paths.kml.

``mission.yaml`` is a copy of the mission file, written when the run starts,
so ``gcs replay`` has the origin and the area of a folder on its own.

``events.jsonl`` is written as the run goes (:class:`gcs.run_log.EventLog`);
the rest when it ends. ``paths.png`` marks the true targets and obstacles
only when the caller passes the truth (the launcher behind ``gcs run``
reads it from the simulator's ``truth.json``); ``gcs serve`` alone draws
what the GCS knows.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gcs.exports import write_exports
from gcs.plots import PANELS_UP_TO, Disc, VehiclePath, plot_paths
from gcs.searched_ground import SearchedGround
from gcs.station import GroundStation
from protocol.mission_file import MissionPlan


def write_results(
    out_dir: Path, station: GroundStation, wall_time_s: float, truth: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Write ``report.json``, ``paths.png`` and the exports (:mod:`gcs.exports`).

    Returns the report.
    """
    report = station.report(wall_time_s)
    (out_dir / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    plan = station.plan
    paths = [
        VehiclePath(
            system_id=sid,
            track_ne=[(n, e) for _, n, e in view.track],
            waypoints_ne=station.waypoints_sent_ne(sid),
        )
        for sid, view in sorted(station.fleet.vehicles.items())
    ]
    truth = truth or {}
    plot_paths(
        out_dir / "paths.png",
        title=f"{plan.name}: {plan.search.strategy} search, seed {plan.search.seed}",
        area_north_m=plan.area.north_m,
        area_east_m=plan.area.east_m,
        paths=paths,
        estimates_ne=[(t.north_m, t.east_m) for t in station.targets()],
        true_targets=[_disc(t) for t in truth.get("targets", [])],
        true_obstacles=[_disc(o) for o in truth.get("obstacles", [])],
        searched=_searched_ground(station) if len(paths) > PANELS_UP_TO else None,
    )
    write_exports(out_dir, station)
    return report


MISSION_COPY = "mission.yaml"


def copy_mission(out_dir: Path, plan: MissionPlan) -> None:
    """Put a copy of the mission file into the run folder (``gcs replay`` reads it)."""
    (out_dir / MISSION_COPY).write_bytes(plan.source.read_bytes())


def _searched_ground(station: GroundStation) -> NDArray[np.bool_]:
    """The searched ground at the end, from the tracks (one scan circle per track point)."""
    plan = station.plan
    ground = SearchedGround(plan.area, plan.search.scan_radius_m)
    for view in station.fleet.vehicles.values():
        for t_s, north_m, east_m in view.track:
            ground.mark(t_s, north_m, east_m, plan.search.scan_radius_m)
    return ground.searched()


def _disc(record: dict[str, Any]) -> Disc:
    return Disc(float(record["north_m"]), float(record["east_m"]), float(record["radius_m"]))
