"""The operator's page in a real browser: headless Chromium (the Debian package) via Playwright.

The live test starts ``gcs run missions/paper.yaml --http 127.0.0.1:0`` (fleet
and GCS over loopback UDP), opens the page and checks what it draws against
``/api/state``: four vehicle markers, each where its vehicle is (measured
against the area's own rectangle on screen), moving as the vehicle moves; a
detection in the feed and an estimate on the map; no console error, failed
request or request to another host. The replay test drives ``gcs replay`` of
a finished lockstep run: the slider moved to a mission time shows each
vehicle where ``flight.tlog`` has it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, ConsoleMessage, Page, Request, sync_playwright
from pymavlink import mavutil

from gcs.tlog import TLOG_NAME, read_tlog
from protocol.mission_file import load_plan
from tests.fleet_process import ROOT

pytestmark = pytest.mark.integration
CHROMIUM = "/usr/bin/chromium"
#: How far (screen pixels) a marker may sit from where its position maps to.
TOLERANCE_PX = 1.5


@dataclass
class GcsProcess:
    """A ``gcs`` command with a view; its stdout is read in the background."""

    process: subprocess.Popen[str]
    url: str
    lines: list[str] = field(default_factory=list)

    @classmethod
    def start(cls, args: list[str], timeout_s: float = 120.0) -> GcsProcess:
        process = subprocess.Popen(
            [sys.executable, "-m", "gcs", *args],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            stdin=subprocess.DEVNULL,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        assert process.stdout is not None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            line = process.stdout.readline()
            if line.startswith("view: "):
                gcs = cls(process, line.split()[1])
                threading.Thread(target=gcs._drain, daemon=True).start()
                return gcs
            if not line and process.poll() is not None:
                break
        process.kill()
        process.wait()
        raise AssertionError(f"no view line from gcs {' '.join(args)}")

    def _drain(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.append(line)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


@dataclass
class Watched:
    """What a page did that it must not: console errors, failed or foreign requests."""

    base: str
    problems: list[str] = field(default_factory=list)

    def attach(self, page: Page) -> None:
        page.on("console", self._console)
        page.on("pageerror", lambda exc: self.problems.append(f"page error: {exc}"))
        page.on("requestfailed", self._failed)
        page.on("request", self._request)

    def _console(self, msg: ConsoleMessage) -> None:
        if msg.type == "error":
            self.problems.append(f"console: {msg.text}")

    def _failed(self, request: Request) -> None:
        self.problems.append(f"failed: {request.url} {request.failure}")

    def _request(self, request: Request) -> None:
        if not request.url.startswith(self.base):
            self.problems.append(f"foreign request: {request.url}")


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield chromium
        chromium.close()


#: In the page: the mission time of the snapshot drawn (NaN before the first).
SHOWN_T = "(window.gcsView.state ? window.gcsView.state.mission_time_s : NaN)"

#: In the page: every drawn vehicle marker's screen position (its icon's origin), the
#: position it was drawn for, and the area rectangle's screen box.
MARKERS_JS = """
() => {
  const area = document.getElementById("area").getBoundingClientRect();
  const shown = window.gcsView.state;
  const markers = {};
  for (const g of document.querySelectorAll("#fleet g.vehicle:not([display])")) {
    const m = g.querySelector("path.icon").getScreenCTM();
    markers[g.dataset.sid] = {x: m.e, y: m.f, north_m: Number(g.dataset.north),
                              east_m: Number(g.dataset.east)};
  }
  return {t: shown.mission_time_s, area: {left: area.left, right: area.right, top: area.top,
          bottom: area.bottom}, markers, vehicles: shown.vehicles, area_m: shown.area};
}
"""

#: In the page: the drawing and ``/api/state`` fetched at the same mission time.
SAME_TIME_JS = (
    """
async () => {
  const drawing = """
    + MARKERS_JS
    + """;
  for (let i = 0; i < 100; i++) {
    const api = await (await fetch("/api/state")).json();
    const drawn = drawing();
    if (api.mission_time_s === drawn.t) return {api, drawn};
    await new Promise((r) => setTimeout(r, 20));
  }
  return null;
}
"""
)


def expected_px(drawn: dict[str, Any], north_m: float, east_m: float) -> tuple[float, float]:
    """Where a position falls on screen, from the area rectangle's own box."""
    box, area = drawn["area"], drawn["area_m"]
    fx = (east_m - area["east_m"][0]) / (area["east_m"][1] - area["east_m"][0])
    fy = (area["north_m"][1] - north_m) / (area["north_m"][1] - area["north_m"][0])
    return (
        box["left"] + fx * (box["right"] - box["left"]),
        box["top"] + fy * (box["bottom"] - box["top"]),
    )


def assert_markers_at(drawn: dict[str, Any], positions: dict[int, tuple[float, float]]) -> None:
    assert sorted(int(s) for s in drawn["markers"]) == sorted(positions)
    for sid, (north_m, east_m) in positions.items():
        marker = drawn["markers"][str(sid)]
        x, y = expected_px(drawn, north_m, east_m)
        assert abs(marker["x"] - x) <= TOLERANCE_PX and abs(marker["y"] - y) <= TOLERANCE_PX, (
            sid,
            marker,
            (x, y),
        )


def at_same_time(page: Page) -> tuple[dict[str, Any], dict[str, Any]]:
    result = page.evaluate(SAME_TIME_JS)
    assert result is not None, "the page never showed the snapshot /api/state served"
    return result["api"], result["drawn"]


def test_live_page_draws_the_fleet_where_api_state_has_it(browser: Browser, tmp_path: Path) -> None:
    started_s = time.time()
    gcs = GcsProcess.start(
        ["run", "missions/paper.yaml", "--out", str(tmp_path / "run"), "--http", "127.0.0.1:0"]
    )
    try:
        page = browser.new_page(viewport={"width": 1400, "height": 850})
        watched = Watched(gcs.url)
        watched.attach(page)
        page.goto(gcs.url)
        page.wait_for_function(
            "document.querySelectorAll('#fleet g.vehicle:not([display])').length === 4",
            timeout=60_000,
        )
        api, drawn = at_same_time(page)
        first = {v["system_id"]: (v["north_m"], v["east_m"]) for v in api["vehicles"]}
        assert_markers_at(drawn, first)
        page.wait_for_function(f"{SHOWN_T} > {api['mission_time_s'] + 20}")
        api2, drawn2 = at_same_time(page)
        later = {v["system_id"]: (v["north_m"], v["east_m"]) for v in api2["vehicles"]}
        assert_markers_at(drawn2, later)
        for sid in first:
            moved_m = abs(later[sid][0] - first[sid][0]) + abs(later[sid][1] - first[sid][1])
            moved_px = abs(
                drawn2["markers"][str(sid)]["x"] - drawn["markers"][str(sid)]["x"]
            ) + abs(drawn2["markers"][str(sid)]["y"] - drawn["markers"][str(sid)]["y"])
            assert moved_m > 100 and moved_px > 5, (sid, moved_m, moved_px)
        page.wait_for_selector("#feed .event.Detection", timeout=120_000)
        page.wait_for_selector("#world circle.estimate", timeout=30_000)
        page.screenshot(path=str(tmp_path / "view.png"))
        assert (tmp_path / "view.png").stat().st_size > 10_000
        assert watched.problems == []
        page.close()
    finally:
        gcs.stop()
    # Over UDP the log is stamped with wall time, and a stopped run leaves it whole.
    records, torn = read_tlog((tmp_path / "run" / TLOG_NAME).read_bytes())
    assert records and not torn
    assert started_s <= records[0][0] <= records[-1][0] <= time.time()


def tlog_positions(run_dir: Path, t_s: float) -> dict[int, tuple[float, float]]:
    """Each vehicle's last GLOBAL_POSITION_INT at or before mission time ``t_s``, in NED."""
    origin = load_plan(str(run_dir / "mission.yaml")).origin
    os.environ["MAVLINK20"] = "1"
    conn = mavutil.mavlink_connection(str(run_dir / "flight.tlog"))
    where: dict[int, tuple[float, float]] = {}
    while (msg := conn.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        if msg.time_boot_ms <= t_s * 1000:
            where[msg.get_srcSystem()] = origin.from_degE7(msg.lat, msg.lon)
    conn.close()
    return where


@pytest.mark.wall_clock_free
def test_replay_slider_shows_each_vehicle_where_the_tlog_has_it(
    browser: Browser, tmp_path: Path
) -> None:
    run_dir = tmp_path / "run"
    subprocess.run(
        [sys.executable, "-m", "gcs", "run", "missions/paper.yaml", "--lockstep",
         "--out", str(run_dir)],
        cwd=ROOT, check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    gcs = GcsProcess.start(["replay", str(run_dir), "--http", "127.0.0.1:0"])
    try:
        page = browser.new_page(viewport={"width": 1400, "height": 850})
        watched = Watched(gcs.url)
        watched.attach(page)
        page.goto(gcs.url)
        page.wait_for_selector("#slider", state="visible")
        for wanted_s in (150.0, 420.0):
            page.evaluate(
                "(t) => { const s = document.getElementById('slider'); s.value = t; "
                "s.dispatchEvent(new Event('input')); }",
                wanted_s,
            )
            page.wait_for_function(f"Math.abs({SHOWN_T} - {wanted_s}) <= 1")
            drawn = page.evaluate(MARKERS_JS)
            assert_markers_at(drawn, tlog_positions(run_dir, drawn["t"]))
        assert page.locator("#world circle.truth.target").count() == 1
        assert watched.problems == []
        page.close()
    finally:
        gcs.stop()
