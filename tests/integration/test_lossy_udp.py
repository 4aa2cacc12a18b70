"""The paper mission over real loopback UDP through a faulty link: 20 % of the datagrams lost
each way, 50 ms latency and 20 ms jitter (which reorders), as `simfleet up --link-*` makes
it. `gcs serve` and the fleet run as processes; the test stops them as soon as the target
is pinpointed.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from tests.fleet_process import LOOPBACK, ROOT, FleetProcess, free_udp_port
from tests.integration.test_gcs_run import started_gcs, stop_once_pinpointed

pytestmark = pytest.mark.integration
SPEEDUP = 40.0
LINK = ["--link-loss", "0.2", "--link-latency-ms", "50", "--link-jitter-ms", "20"]
TRUE_TARGET_NE = (2600.0, 2900.0)  # missions/paper.yaml's world
_LINK_STATUS = re.compile(r"link lost=(\d+) duplicated=(\d+)")


def test_paper_mission_through_a_lossy_jittery_link_pinpoints_its_target_within_50_m(
    tmp_path: Path,
) -> None:
    listen = f"{LOOPBACK}:{free_udp_port()}"
    mission = ROOT / "missions" / "paper.yaml"
    serve_args = ["serve", "--mission", str(mission), "--listen", listen, "--out", str(tmp_path)]
    with (
        started_gcs([*serve_args, "--wait-s", "20"]) as serve,
        FleetProcess.start(mission, n=4, speedup=SPEEDUP, outs=[listen], extra=LINK) as fleet,
    ):
        _, stderr = stop_once_pinpointed(serve, tmp_path, 1, 90)
        fleet.stop()
    assert serve.returncode == 0, stderr[-2000:]
    report = json.loads((tmp_path / "report.json").read_text())
    (target,) = [t for t in report["targets"] if t["pinpointed_s"] is not None]
    error_m = math.hypot(
        target["north_m"] - TRUE_TARGET_NE[0], target["east_m"] - TRUE_TARGET_NE[1]
    )
    assert error_m < 50.0, report["targets"]
    # The link did lose datagrams, and the mission protocol made up for it.
    lost = [int(m[1]) for line in fleet.stdout if (m := _LINK_STATUS.search(line))]
    assert lost and lost[-1] > 0, fleet.stdout[-5:]
    assert sum(report["upload_resends"].values()) > 0, report
    assert set(report["waypoints_sent"]) == {"1", "2", "3", "4"}
