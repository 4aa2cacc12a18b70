"""The run folder's exports: QGroundControl plans, GeoJSON and KML; the big-fleet overview."""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from pathlib import Path

import geojson
import pytest
from lxml import etree
from matplotlib import image

from gcs.launcher import run_lockstep
from gcs.plots import VehiclePath, plot_paths
from gcs.station import GroundStation, roles_text
from protocol.mission_file import Mission, load_mission
from tests.fleet_process import ROOT
from tests.qgc_plan import PlanRejected, check_plan, item_position


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Mission, dict]:
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    mission = replace(mission, search=replace(mission.search, time_limit_s=300.0))
    out = tmp_path_factory.mktemp("exports")
    outcome = run_lockstep(mission, out)
    return out, mission, outcome.report


def test_each_vehicle_plan_loads_through_qgroundcontrols_loader(run: tuple) -> None:
    out, mission, report = run
    for sid in report["vehicles"]:
        doc = json.loads((out / "plans" / f"vehicle-{sid}.plan").read_text())
        check_plan(doc)
        items = doc["mission"]["items"]
        assert len(items) == report["waypoints_sent"][str(sid)]
        assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))
        for item in items:
            assert item["params"][1] == mission.search.acceptance_radius_m
            assert item["params"][3] is None  # yaw NaN: the vehicle chooses
            lat, lon, alt = item_position(item)
            assert abs(lat - mission.origin.lat_deg) < 0.1
            assert abs(lon - mission.origin.lon_deg) < 0.1
            assert alt == mission.altitude_m


def test_the_plan_checker_refuses_what_qgroundcontrol_refuses(run: tuple) -> None:
    out, _, _ = run
    good = json.loads((out / "plans" / "vehicle-1.plan").read_text())
    breakages = [
        lambda d: d["mission"]["items"][0]["params"].pop(),  # 6 params
        lambda d: d.update(rallyPoints={}),  # QGroundControl needs version and points
        lambda d: d["mission"].pop("firmwareType"),
        lambda d: d["mission"].update(version=3),
        lambda d: d["mission"]["items"][0].pop("AMSLAltAboveTerrain"),
        lambda d: d["mission"]["items"][0].update(AMSLAltAboveTerrain=1228.65),  # must be null
        lambda d: d["mission"]["items"][0].update(autoContinue=1),  # a Bool, not a number
        lambda d: d["mission"].update(plannedHomePosition=[55.0, -4.0]),
    ]
    for breakage in breakages:
        doc = copy.deepcopy(good)
        breakage(doc)
        with pytest.raises(PlanRejected):
            check_plan(doc)


def test_paths_geojson_is_valid_with_longitude_first(run: tuple) -> None:
    out, mission, report = run
    collection = geojson.loads((out / "paths.geojson").read_text())
    assert collection.is_valid, collection.errors()
    lines = [f for f in collection["features"] if f["geometry"]["type"] == "LineString"]
    points = [f for f in collection["features"] if f["geometry"]["type"] == "Point"]
    assert [f["properties"]["system_id"] for f in lines] == report["vehicles"]
    assert len(points) == len(report["targets"])
    for feature in collection["features"]:
        coords = feature["geometry"]["coordinates"]
        for lon, lat, _ in coords if feature["geometry"]["type"] == "LineString" else [coords]:
            assert abs(lon - mission.origin.lon_deg) < 0.1  # -4.29: longitude first
            assert abs(lat - mission.origin.lat_deg) < 0.1  # 55.87
    target = points[0]["geometry"]["coordinates"]
    north_m, east_m = mission.origin.to_local(target[1], target[0])
    estimate = report["targets"][0]
    assert abs(north_m - estimate["north_m"]) < 1.0 and abs(east_m - estimate["east_m"]) < 1.0


def test_paths_kml_holds_the_same_tracks_and_estimates(run: tuple) -> None:
    out, _, _ = run
    tree = etree.parse(str(out / "paths.kml"))
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    features = json.loads((out / "paths.geojson").read_text())["features"]
    marks = tree.findall(".//k:Placemark", ns)
    assert len(marks) == len(features)
    first = marks[0].find(".//k:coordinates", ns).text.split()[0]
    assert [float(v) for v in first.split(",")] == features[0]["geometry"]["coordinates"][0]


def panel_height_px(tmp_path: Path, vehicles: int) -> int:
    paths = [
        VehiclePath(sid, [(0.0, 100.0 * sid), (500.0, 100.0 * sid)], [(500.0, 100.0 * sid)])
        for sid in range(1, vehicles + 1)
    ]
    png = tmp_path / f"paths-{vehicles}.png"
    plot_paths(png, "t", (0.0, 4000.0), (0.0, 4000.0), paths, [(200.0, 300.0)])
    return int(image.imread(png).shape[0])


def test_paths_png_past_8_vehicles_is_one_overview_panel(tmp_path: Path) -> None:
    eight, nine = panel_height_px(tmp_path, 8), panel_height_px(tmp_path, 9)
    assert eight == 4 * 6 * 80  # four rows of panels, 6 in at 80 dpi
    assert nine == 10 * 80  # one square overview


def test_status_line_past_8_vehicles_counts_the_roles() -> None:
    assert roles_text({1: "search", 2: "pinpoint t1"}) == "1:search 2:pinpoint t1"
    many = {i: "search" for i in range(1, 61)}
    many.update({61: "pinpoint t1", 62: "pinpoint t1", 63: "pinpoint t2", 64: "lost"})
    assert roles_text(many) == "search 60, pinpoint 3, lost 1"
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    big = replace(mission, swarm=replace(mission.swarm, size=12))
    assert "roles[migrate 12]" in GroundStation(big.plan()).status_line()
