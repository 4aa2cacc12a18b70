"""MAVSDK (the ``mavsdk`` PyPI package) against `simfleet up` running as a process.

Connects with ``udpout://127.0.0.1:<port>``, sees an autopilot, watches the
position move at trim speed x speedup, uploads a 5-waypoint mission with
MissionRaw, downloads it back, follows mission progress to the last item and
clears it.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from geometry.frames import GeoOrigin
from protocol.dialect_module import mavlink
from tests.fleet_process import LOOPBACK, FleetProcess, write_mission

mavsdk = pytest.importorskip("mavsdk")

from mavsdk.plugins.mission_raw.mission_raw import (  # noqa: E402
    MissionItem as RawItem,
)
from mavsdk.plugins.mission_raw.mission_raw import MissionRaw, MissionRawResult  # noqa: E402
from mavsdk.plugins.telemetry.telemetry import Telemetry  # noqa: E402

pytestmark = pytest.mark.peer
SPEEDUP = 20.0
TRIM_MPS = 42.08
ORIGIN = GeoOrigin(55.8721, -4.2882)


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FleetProcess]:
    folder: Path = tmp_path_factory.mktemp("mavsdk")
    with FleetProcess.start(write_mission(folder), n=1, speedup=SPEEDUP) as f:
        yield f


def _ne(position: object) -> tuple[float, float]:
    lat = round(position.latitude_deg * 1e7)  # type: ignore[attr-defined]
    lon = round(position.longitude_deg * 1e7)  # type: ignore[attr-defined]
    return ORIGIN.from_degE7(lat, lon)


def test_mavsdk_flies_a_mission_raw_on_simfleet_up(fleet: FleetProcess) -> None:
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    sdk = mavsdk.Mavsdk(config)
    try:
        sdk.add_any_connection(f"udpout://{LOOPBACK}:{fleet.port(1)}")
        system = sdk.first_autopilot(10.0)
        assert system is not None, "MAVSDK found no autopilot"
        assert system.has_autopilot()
        assert system.is_connected()
        telemetry, mission = Telemetry(system), MissionRaw(system)

        # Positions sampled over ~1.5 wall s: path length / wall time = trim x speedup.
        samples: list[tuple[float, tuple[float, float]]] = []
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            position = telemetry.position()
            if math.isfinite(position.latitude_deg):
                point = _ne(position)
                if not samples or point != samples[-1][1]:
                    samples.append((time.monotonic(), point))
            time.sleep(0.05)
        assert len(samples) > 10
        path_m = sum(math.dist(a, b) for (_, a), (_, b) in itertools.pairwise(samples))
        speed = path_m / (samples[-1][0] - samples[0][0]) / SPEEDUP
        assert speed == pytest.approx(TRIM_MPS, rel=0.25)

        # Five waypoints ahead along the current track, 400 m apart.
        (_, a), (_, b) = samples[-2], samples[-1]
        track = math.atan2(b[1] - a[1], b[0] - a[0])
        items = []
        for seq in range(5):
            d = 900.0 + 400.0 * seq
            lat, lon = ORIGIN.to_degE7(b[0] + d * math.cos(track), b[1] + d * math.sin(track))
            items.append(
                RawItem(
                    seq,
                    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    mavlink.MAV_CMD_NAV_WAYPOINT,
                    int(seq == 0),
                    1,
                    0.0,
                    200.0,
                    0.0,
                    math.nan,
                    lat,
                    lon,
                    1228.65,
                    0,
                )
            )
        assert mission.upload_mission(items) == MissionRawResult.SUCCESS
        got = mission.download_mission()
        assert [(i.seq, i.x, i.y, i.command, i.param2) for i in got] == [
            (i.seq, i.x, i.y, i.command, i.param2) for i in items
        ]

        # Mission progress runs through to the last item (~2.5 km, ~60 s simulated).
        seen: list[int] = []
        deadline = time.monotonic() + 90.0 / SPEEDUP * 3
        while time.monotonic() < deadline:
            progress = mission.mission_progress()
            if not seen or progress.current != seen[-1]:
                seen.append(progress.current)
            if progress.total == 5 and progress.current == 5:
                break
            time.sleep(0.05)
        # Every item in turn; MAVSDK reports current == total once the last is reached.
        assert seen == [0, 1, 2, 3, 4, 5], seen

        mission.clear_mission()
        assert mission.download_mission() == []
    finally:
        sdk.destroy()
