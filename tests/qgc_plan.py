"""A checker of QGroundControl ``.plan`` files that follows QGroundControl's own loader.

Written from its sources (``PlanMasterController::loadFromFile``,
``JsonHelper::validateExternalQGCJsonFile`` / ``validateKeys``,
``MissionController::_loadJsonMissionFileV2``, ``SimpleMissionItem::load``,
``MissionItem::load``, ``GeoFenceController::load``,
``RallyPointController::load``), which are stricter than the format's
documentation: e.g. an empty ``rallyPoints`` object is refused (it needs
``version`` and ``points``), ``params`` must hold exactly 7 values, each
a number or null (NaN), and ``AMSLAltAboveTerrain``, declared of type Null,
must be null. Only the current mission format (version 2) is followed.
:func:`check_plan` raises :class:`PlanRejected` with the message QGroundControl
would show.
"""

from __future__ import annotations

import math
from typing import Any


class PlanRejected(Exception):
    """QGroundControl would refuse to load the plan."""


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


# QJsonValue types as JsonHelper::validateKeyTypes checks them: a null passes for a
# "Double" ("Null type signals a NaN on a double value"), and a key declared "Null"
# (AMSLAltAboveTerrain) must be null.
def _is(value: Any, kind: str) -> bool:
    if kind == "Double":
        return value is None or _number(value)
    if kind == "Null":
        return value is None
    return isinstance(value, {"String": str, "Bool": bool, "Array": list, "Object": dict}[kind])


def _validate_keys(obj: dict[str, Any], keys: list[tuple[str, str, bool]]) -> None:
    for key, kind, required in keys:
        if key not in obj:
            if required:
                raise PlanRejected(f"The following required keys are missing: {key}")
            continue
        if not _is(obj[key], kind):
            raise PlanRejected(f"Incorrect value type - key:type:expected {key}:{kind}")


def _geo_coordinate(value: Any, altitude_required: bool) -> None:
    """JsonHelper::loadGeoCoordinate: [lat, lon(, alt)] of numbers, a valid position."""
    if not isinstance(value, list) or len(value) != (3 if altitude_required else 2):
        raise PlanRejected("Coordinate array must contain lat, lon and altitude")
    if not all(_number(v) for v in value):
        raise PlanRejected("Coordinate values must be numbers")
    lat, lon = value[0], value[1]
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise PlanRejected(f"Invalid coordinate {lat}, {lon}")


def _simple_item(item: dict[str, Any]) -> None:
    """SimpleMissionItem::load -> MissionItem::load (format version 2, params array)."""
    _validate_keys(
        item,
        [
            ("type", "String", True),
            ("frame", "Double", True),
            ("command", "Double", True),
            ("params", "Array", True),
            ("autoContinue", "Bool", True),
            ("doJumpId", "Double", False),
        ],
    )
    if item["type"] != "SimpleItem":
        raise PlanRejected(f"Type found: {item['type']} must be: SimpleItem")
    params = item["params"]
    if len(params) != 7:
        raise PlanRejected("params key must contains 7 values")
    for i, param in enumerate(params, start=1):
        if not (param is None or _number(param)):
            raise PlanRejected(f"Param {i} incorrect type, must be double or null")
    if any(k in item for k in ("AltitudeMode", "Altitude", "AMSLAltAboveTerrain")):
        _validate_keys(
            item,
            [
                ("AltitudeMode", "Double", True),
                ("Altitude", "Double", True),
                ("AMSLAltAboveTerrain", "Null", True),
            ],
        )


def check_plan(doc: Any) -> None:
    """Raise :class:`PlanRejected` where QGroundControl's loader would refuse ``doc``."""
    if not isinstance(doc, dict):
        raise PlanRejected("Root of json file is not an object")
    _validate_keys(
        doc,
        [
            ("fileType", "String", True),
            ("version", "Double", True),
            ("groundStation", "String", True),
        ],
    )
    if doc["fileType"] != "Plan":
        raise PlanRejected(f"File type is incorrect: {doc['fileType']}, expected Plan")
    if doc["version"] != 1:
        raise PlanRejected(f"File version {doc['version']} is not supported (1)")
    _validate_keys(
        doc,
        [
            ("mission", "Object", True),
            ("geoFence", "Object", True),
            ("rallyPoints", "Object", True),
        ],
    )
    mission = doc["mission"]
    _validate_keys(mission, [("version", "Double", True)])
    if mission["version"] != 2:  # (1 is the old format, with its own loader)
        raise PlanRejected(f"Unsupported mission version {mission['version']}")
    _validate_keys(
        mission,
        [
            ("plannedHomePosition", "Array", True),
            ("items", "Array", True),
            ("firmwareType", "Double", True),
            ("vehicleType", "Double", False),
            ("cruiseSpeed", "Double", False),
            ("hoverSpeed", "Double", False),
            ("globalPlanAltitudeMode", "Double", False),
        ],
    )
    _geo_coordinate(mission["plannedHomePosition"], altitude_required=True)
    for i, item in enumerate(mission["items"]):
        if not isinstance(item, dict):
            raise PlanRejected(f"Mission item {i} is not an object")
        _validate_keys(item, [("type", "String", True)])
        if item["type"] != "SimpleItem":
            raise PlanRejected(f"Unknown item type: {item['type']}")
        _simple_item(item)
    fence = doc["geoFence"]
    if "version" in fence and fence["version"] != 1:
        _validate_keys(
            fence,
            [
                ("version", "Double", True),
                ("circles", "Array", True),
                ("polygons", "Array", True),
                ("breachReturn", "Array", False),
            ],
        )
        if fence["version"] != 2:
            raise PlanRejected("GeoFence supports version 2")
    rally = doc["rallyPoints"]
    if not ("version" in rally and rally["version"] == 1):
        _validate_keys(rally, [("version", "Double", True), ("points", "Array", True)])
        if rally["version"] != 2:
            raise PlanRejected("Rally: supports version 2")


def item_position(item: dict[str, Any]) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m) of a simple item; NaN where null."""
    lat, lon, alt = (math.nan if p is None else float(p) for p in item["params"][4:7])
    return lat, lon, alt
