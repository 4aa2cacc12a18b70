"""gcs campaign end to end on a short mission: same rows inline, in a pool and on Dask; resume."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from gcs.cli import main

pytestmark = pytest.mark.integration

MISSION = """\
name: campaign-test
origin: {lat: 55.8721, lon: -4.2882}
area: {north_m: [0, 1200], east_m: [0, 1200]}
swarm:
  size: 2
  entry: {north_m: -200, east_m: -200}
search:
  strategy: paper
  time_limit_s: 90
  seed: 5
world:
  random_targets: {count: 1, radius_m: 250}
  obstacles:
    - {north_m: 600, east_m: 600, radius_m: 30}
"""


@pytest.fixture(scope="module")
def mission_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("mission") / "short.yaml"
    path.write_text(MISSION)
    return path


def _rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "campaign.csv").open() as f:
        return list(csv.DictReader(f))


def _campaign(*argv: str) -> None:
    assert main(["campaign", *argv]) == 0


def test_same_rows_inline_pool_and_dask(mission_file: Path, tmp_path: Path) -> None:
    from dask.distributed import LocalCluster

    args = [str(mission_file), "--runs", "2", "--strategies", "paper,random"]
    _campaign(*args, "--workers", "1", "--out", str(tmp_path / "one"))
    _campaign(*args, "--workers", "2", "--out", str(tmp_path / "pool"))
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
        scheduler_port=0, dashboard_address=None,
    ) as cluster:  # fmt: skip
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        _campaign(*args, "--scheduler", address, "--out", str(tmp_path / "dask"))
    one = _rows(tmp_path / "one")
    assert [(r["strategy"], r["seed"]) for r in one] == [
        ("paper", "5"), ("paper", "6"), ("random", "5"), ("random", "6"),
    ]  # fmt: skip
    assert _rows(tmp_path / "pool") == one
    assert _rows(tmp_path / "dask") == one
    assert any(r["first_detection_s"] for r in one)  # the runs do find something
    for name in ("summary.md", "campaign.png", "campaign.json", "mission.yaml"):
        assert (tmp_path / "dask" / name).exists()
    summary = (tmp_path / "one" / "summary.md").read_text()
    assert "| paper | 2 |" in summary and "| random | 2 |" in summary and "T* =" in summary


@pytest.mark.wall_clock_free
def test_resume_runs_only_the_missing_seeds(
    mission_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "c"
    _campaign(str(mission_file), "--runs", "1", "--workers", "1", "--out", str(out),
              "--run-folders")  # fmt: skip
    first = _rows(out)
    assert len(first) == 1 and (out / "runs" / "paper-5" / "events.jsonl").exists()
    assert not (out / "runs" / "paper-5" / "paths.png").exists()
    # An interrupted campaign: its table ends with a torn line; resume to 2 runs.
    with (out / "campaign.csv").open("a") as f:
        f.write("paper,6,tru")
    capsys.readouterr()
    _campaign("--resume", str(out), "--runs", "2", "--workers", "1")
    assert "1 runs in" in capsys.readouterr().out  # seed 5 was not flown again
    rows = _rows(out)
    assert [r["seed"] for r in rows] == ["5", "6"] and rows[0] == first[0]
    # Nothing left to do: resuming again flies nothing and changes nothing.
    _campaign("--resume", str(out), "--workers", "1")
    assert "0 runs in" in capsys.readouterr().out
    assert _rows(out) == rows
