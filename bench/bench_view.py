"""The live view with 200 vehicles: station CPU with the view off and on, and whether the page
keeps up.

For each case a `simfleet up --n 200 --speedup 1` process feeds a `gcs serve` process over
loopback UDP (the paper mission's set-up with the swarm and the area scaled up: 200 Pumas,
a 12 km square). After a warm-up (discovery, first uploads), over ``--seconds`` wall
seconds:

- station CPU: user + system time of the `gcs serve` process (``/proc/<pid>/stat``) per
  wall second, in per cent of one core, and per second of mission time (on a shared
  machine the fleet may fall behind the wall clock, and the station then has less to do);
- the view's own cost inside the station, measured in-process on a 200-vehicle picture:
  building a snapshot (4 a second) and feeding the searched ground a reading (5 Hz per
  vehicle);
- with the view on, one headless Chromium page (the Debian package, via Playwright) is
  open on it: the snapshots it drew per second, the milliseconds each took to draw, and
  how far the page's mission time ran behind the station's at the end (lag). The view
  keeps up when the page draws >= 2 snapshots per second and its lag stays under a second.

Run: ``python bench/bench_view.py [--vehicles 200] [--seconds 30] [--warmup 25]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from tests.fleet_process import LOOPBACK, FleetProcess, free_udp_port, write_mission  # noqa: E402

CHROMIUM = "/usr/bin/chromium"


def big_mission(vehicles: int) -> str:
    text = (ROOT / "missions" / "paper.yaml").read_text()
    text = text.replace(
        "area: {north_m: [0, 4000], east_m: [0, 4000]}",
        "area: {north_m: [0, 12000], east_m: [0, 12000]}",
    )
    return text.replace("size: 4", f"size: {vehicles}")


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def mission_time_s(out_dir: Path) -> float:
    """The mission time of the station's newest status line (``t=  12.3s ...``)."""
    lines = [
        line for line in (out_dir / "status.txt").read_text().splitlines() if line.startswith("t=")
    ]
    return float(lines[-1][2:].split("s", 1)[0]) if lines else 0.0


def one_case(mission: Path, vehicles: int, view: bool, seconds: float, warmup_s: float) -> dict:
    listen = free_udp_port()
    out_dir = Path(tempfile.mkdtemp(prefix="bench-view-"))
    args = [sys.executable, "-m", "gcs", "serve", "--mission", str(mission),
            "--listen", f"{LOOPBACK}:{listen}", "--out", str(out_dir)]  # fmt: skip
    if view:
        args += ["--http", f"{LOOPBACK}:0"]
    status = (out_dir / "status.txt").open("w")
    gcs = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=status, text=True)
    url = None
    if view:
        assert gcs.stdout is not None
        url = gcs.stdout.readline().split()[1]
    result: dict = {"view": view}
    with FleetProcess.start(
        mission, n=vehicles, speedup=1.0, outs=[f"{LOOPBACK}:{listen}"], timeout_s=120
    ):
        try:
            page = playwright = browser = None
            if view:
                from playwright.sync_api import sync_playwright

                playwright = sync_playwright().start()
                browser = playwright.chromium.launch(
                    executable_path=CHROMIUM, args=["--no-sandbox"]
                )
                page = browser.new_page(viewport={"width": 1400, "height": 850})
                page.goto(url)
            time.sleep(warmup_s)
            if page is not None:
                before = page.evaluate("({...window.gcsView.stats})")
            cpu0, wall0, t0 = cpu_s(gcs.pid), time.monotonic(), mission_time_s(out_dir)
            time.sleep(seconds)
            cpu1, wall1, t1 = cpu_s(gcs.pid), time.monotonic(), mission_time_s(out_dir)
            result["station_cpu_pct"] = 100 * (cpu1 - cpu0) / (wall1 - wall0)
            result["mission_s_per_s"] = (t1 - t0) / (wall1 - wall0)
            result["cpu_ms_per_mission_s"] = 1000 * (cpu1 - cpu0) / max(1e-9, t1 - t0)
            if page is not None:
                after = page.evaluate("({...window.gcsView.stats})")
                shown_t = page.evaluate("window.gcsView.state.mission_time_s")
                with urllib.request.urlopen(url + "api/state") as r:
                    station_t = json.load(r)["mission_time_s"]
                drawn = after["shown"] - before["shown"]
                result["snapshots_per_s"] = drawn / (wall1 - wall0)
                result["draw_ms"] = (after["busy_ms"] - before["busy_ms"]) / max(1, drawn)
                result["lag_s"] = station_t - shown_t
                result["vehicles_shown"] = page.locator("#fleet g.vehicle:not([display])").count()
                browser.close()
                playwright.stop()
        finally:
            gcs.terminate()
            gcs.wait(30)
    return result


def in_process_cost(mission: Path, vehicles: int) -> tuple[float, float]:
    """The view's own cost inside the station: ms per snapshot, us per sensor reading."""
    from gcs.fleet_view import SensorReading, VehicleView
    from gcs.station import GroundStation
    from gcs.web.live import LiveView
    from protocol.mission_file import load_plan

    station = GroundStation(load_plan(str(mission)))
    rng = np.random.default_rng(1)
    for sid in range(1, vehicles + 1):
        n, e = rng.uniform(0, 12000, 2)
        station.fleet.vehicles[sid] = VehicleView(
            sid, time_s=100.0, north_m=n, east_m=e, alt_m=1228.0, heading_deg=90.0,
            ground_speed_mps=42.0, mission_seq=0, mission_total=2,
            track=[(t, n, e) for t in range(300)],
        )  # fmt: skip
    live = LiveView(station)
    start = time.perf_counter()
    for _ in range(20):
        live.publish(force=True)
    snapshot_ms = (time.perf_counter() - start) / 20 * 1000
    readings = [
        SensorReading(1 + i % vehicles, i / 1000, *rng.uniform(0, 12000, 2), 0.0, 250.0)
        for i in range(5000)
    ]
    live.on_event(readings[0].time_s, readings[0])  # loads the compiled raster kernel
    start = time.perf_counter()
    for reading in readings:
        live.on_event(reading.time_s, reading)
    reading_us = (time.perf_counter() - start) / len(readings) * 1e6
    return snapshot_ms, reading_us


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vehicles", type=int, default=200)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--warmup", type=float, default=25.0)
    parser.add_argument("--cases", default="off,on", help="in this order, e.g. on,off")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench-view-"))
    mission = write_mission(folder, big_mission(args.vehicles))
    print(f"{args.vehicles} vehicles at speedup 1, {args.seconds:.0f} s after {args.warmup:.0f} s")
    snapshot_ms, reading_us = in_process_cost(mission, args.vehicles)
    per_s = 4 * snapshot_ms + 5 * args.vehicles * reading_us / 1000
    print(
        f"view's own cost in the station: {snapshot_ms:.1f} ms per snapshot (4 a second), "
        f"{reading_us:.0f} us per sensor reading ({5 * args.vehicles} a second): "
        f"{per_s:.0f} ms per second, {per_s / 10:.1f} % of a core"
    )
    ok = True
    for view in (case == "on" for case in args.cases.split(",")):
        r = one_case(mission, args.vehicles, view, args.seconds, args.warmup)
        line = (
            f"view {'on ' if view else 'off'}: "
            f"station CPU {r['station_cpu_pct']:5.1f} % of a core, "
            f"mission time {r['mission_s_per_s']:.2f} s per wall s, "
            f"{r['cpu_ms_per_mission_s']:.0f} CPU ms per mission s"
        )
        if view:
            line += (
                f"; page drew {r['snapshots_per_s']:.1f} snapshots/s, {r['draw_ms']:.0f} ms each, "
                f"lag {r['lag_s']:.2f} s, {r['vehicles_shown']} vehicles on the map"
            )
            ok = (
                r["snapshots_per_s"] >= 2.0
                and r["lag_s"] < 1.0
                and r["vehicles_shown"] == args.vehicles
            )
        print(line, flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
