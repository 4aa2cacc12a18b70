"""Files other tools open, written into the run folder when a run ends.

- ``plans/vehicle-<id>.plan``: every waypoint delivered to the vehicle, in
  order, as a QGroundControl plan (JSON ``fileType: "Plan"``, version 1; the
  mission in version 2, simple items only). Items are ``MAV_CMD_NAV_WAYPOINT``
  in ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (QGroundControl's own plan files use the
  float frame and upload in the ``_INT`` twin the vehicles were sent), param2
  the acceptance radius, yaw NaN (written ``null``); the planned home is the
  mission origin at 0 m, the altitudes being relative to it. Fence and rally
  points are present and empty, as QGroundControl writes them.
- ``paths.geojson``: a LineString per vehicle's flown track and a Point per
  target estimate (RFC 7946: longitude, latitude, altitude in metres above
  the origin; tracks at the mission altitude, which the vehicles hold).
- ``paths.kml``: the same, for Google Earth and GIS tools.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

from gcs.dispatch import WaypointLike
from gcs.search.config import TRIM_SPEED_MPS
from gcs.station import GroundStation
from protocol.dialect_module import mavlink

PLANS_DIR = "plans"

#: QGroundControl's AltitudeMode "relative to launch" (QGroundControlQmlGlobal::AltMode).
QGC_ALTITUDE_RELATIVE = 1


def write_exports(out_dir: Path, station: GroundStation) -> None:
    """Write the ``.plan`` files, ``paths.geojson`` and ``paths.kml`` of a finished run."""
    plans = out_dir / PLANS_DIR
    plans.mkdir(exist_ok=True)
    for sid in sorted(station.fleet.vehicles):
        points = station.dispatcher.sent_points(sid)
        if points:
            doc = qgc_plan(station, points)
            (plans / f"vehicle-{sid}.plan").write_text(json.dumps(doc, indent=1) + "\n")
    features = geo_features(station)
    collection = {"type": "FeatureCollection", "features": features}
    (out_dir / "paths.geojson").write_text(json.dumps(collection, indent=1) + "\n")
    (out_dir / "paths.kml").write_text(kml(station.plan.name, features))


def qgc_plan(station: GroundStation, points: Sequence[WaypointLike]) -> dict[str, Any]:
    """The QGroundControl plan of one vehicle's delivered waypoints."""
    plan = station.plan
    items = []
    for seq, point in enumerate(points, start=1):
        lat_deg, lon_deg = plan.origin.to_geodetic(point.north_m, point.east_m)
        params = [0.0, point.acceptance_radius_m, 0.0, math.nan, lat_deg, lon_deg, plan.altitude_m]
        items.append(
            {
                "type": "SimpleItem",
                "command": mavlink.MAV_CMD_NAV_WAYPOINT,
                "frame": mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                "params": [None if math.isnan(p) else round(p, 7) for p in params],
                "autoContinue": True,
                "doJumpId": seq,
                "AMSLAltAboveTerrain": None,
                "Altitude": plan.altitude_m,
                "AltitudeMode": QGC_ALTITUDE_RELATIVE,
            }
        )
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "puma-swarm-search",
        "mission": {
            "version": 2,
            "firmwareType": mavlink.MAV_AUTOPILOT_GENERIC,
            "vehicleType": mavlink.MAV_TYPE_HELICOPTER,
            "cruiseSpeed": TRIM_SPEED_MPS,
            "hoverSpeed": TRIM_SPEED_MPS,
            "plannedHomePosition": [plan.origin.lat_deg, plan.origin.lon_deg, 0.0],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }


def geo_features(station: GroundStation) -> list[dict[str, Any]]:
    """GeoJSON features: each vehicle's track, then each target estimate."""
    plan = station.plan
    alt_m = plan.altitude_m

    def position(north_m: float, east_m: float, up_m: float) -> list[float]:
        lat_deg, lon_deg = plan.origin.to_geodetic(north_m, east_m)
        return [round(lon_deg, 7), round(lat_deg, 7), round(up_m, 2)]

    features: list[dict[str, Any]] = []
    for sid, view in sorted(station.fleet.vehicles.items()):
        if len(view.track) < 2:
            continue
        features.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "LineString",
                    "coordinates": [position(n, e, alt_m) for _, n, e in view.track],
                },
                "properties": {"name": f"vehicle {sid}", "system_id": sid},
            }
        )
    for target in station.targets():
        features.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "Point",
                    "coordinates": position(target.north_m, target.east_m, 0.0),
                },
                "properties": {
                    "name": f"target {target.target_id} estimate",
                    "target_id": target.target_id,
                    "sigma_m": None
                    if not math.isfinite(target.estimate_sigma_m)
                    else round(target.estimate_sigma_m, 2),
                    "first_detected_s": round(target.first_detected_s, 2),
                    "pinpointed_s": None
                    if target.pinpointed_s is None
                    else round(target.pinpointed_s, 2),
                },
            }
        )
    return features


def kml(name: str, features: list[dict[str, Any]]) -> str:
    """The GeoJSON features as a KML document (altitudes relative to the ground)."""
    marks = []
    for feature in features:
        geometry = feature["geometry"]
        coords = geometry["coordinates"]
        if geometry["type"] == "LineString":
            text = " ".join(",".join(map(str, c)) for c in coords)
            shape = (
                "<LineString><altitudeMode>relativeToGround</altitudeMode>"
                f"<coordinates>{text}</coordinates></LineString>"
            )
        else:
            shape = f"<Point><coordinates>{','.join(map(str, coords))}</coordinates></Point>"
        label = escape(str(feature["properties"]["name"]))
        marks.append(f"  <Placemark><name>{label}</name>{shape}</Placemark>")
    body = "\n".join(marks)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<kml xmlns="http://www.opengis.net/kml/2.2">\n'
        f"<Document><name>{escape(name)}</name>\n{body}\n</Document>\n</kml>\n"
    )
