"""The search configuration warns of chromosome grids too coarse for the sensor."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.cli import _load
from gcs.search import SearchConfig
from protocol.mission_file import Area, load_plan
from tests.mission_text import paper_variant

PAPER_AREA = Area(north_m=(0.0, 4000.0), east_m=(0.0, 4000.0))


def test_the_papers_grid_draws_no_warning() -> None:
    assert SearchConfig(area=PAPER_AREA, vehicle_ids=(1, 2, 3, 4)).coverage_warnings() == []


@pytest.mark.parametrize(
    ("config", "key"),
    [
        (SearchConfig(area=PAPER_AREA, vehicle_ids=(1,), bits_per_axis=1), "search.bits_per_axis"),
        (
            SearchConfig(area=Area((0.0, 12_000.0), (0.0, 12_000.0)), vehicle_ids=(1,)),
            "search.bits_per_axis",
        ),
        (SearchConfig(area=PAPER_AREA, vehicle_ids=(1,), taboo_radius_m=3000.0), "search.taboo"),
    ],
)
def test_a_grid_too_coarse_for_the_sensor_draws_one_line_naming_the_key(
    config: SearchConfig, key: str
) -> None:
    (line,) = config.coverage_warnings()
    assert line.startswith(key) and "\n" not in line


def test_loading_a_coarse_mission_warns_on_stderr(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mission = tmp_path / "coarse.yaml"
    mission.write_text(paper_variant(bits_per_axis=1))
    _load(load_plan, str(mission))
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"gcs: warning: {mission}: search.bits_per_axis: 1 bits")
