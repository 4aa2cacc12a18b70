"""`simfleet fly`: files written, Fig. 6 mission, user errors."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from simfleet.cli import main

ROOT = Path(__file__).resolve().parents[2]
FIG6 = ROOT / "missions" / "fig6.yaml"


def test_fly_fig6_writes_tracks_and_plot(tmp_path: Path) -> None:
    status = main(
        ["fly", str(FIG6), "--out", str(tmp_path), "--compare-without-avoidance", "--quiet"]
    )
    assert status == 0  # the flight without avoidance collides; only the real one counts
    with (tmp_path / "track-1.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    for column in (
        "t_s",
        "north_m",
        "east_m",
        "alt_m",
        "u_mps",
        "v_mps",
        "psi_deg",
        "fitness",
        "alert",
    ):
        assert column in rows[0]
    assert float(rows[0]["t_s"]) == 0.0 and float(rows[-1]["t_s"]) > 150.0
    assert any(row["alert"] != "0" for row in rows)  # the obstacle was seen
    png = (tmp_path / "tracks.png").read_bytes()
    assert png.startswith(b"\x89PNG")


def test_bad_mission_file_is_one_line_exit_2_no_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(FIG6.read_text().replace("name: paper-fig6", "name: x\nbogus: 1"))
    result = subprocess.run(
        [sys.executable, "-m", "simfleet.cli", "fly", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert "bad.yaml" in result.stderr and "bogus" in result.stderr


def test_missing_file_and_no_waypoints_are_user_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["fly", str(tmp_path / "nope.yaml"), "--out", str(tmp_path)]) == 2
    no_routes = tmp_path / "empty.yaml"
    text = FIG6.read_text()
    no_routes.write_text(text[: text.index("waypoints:")])
    assert main(["fly", str(no_routes), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and "nope.yaml" in err[0] and "waypoints" in err[1]


def test_a_collision_is_reported_instead_of_all_routes_flown_and_exits_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # A circle closing head on at 40 m/s (82 m/s together) is seen 3.7 s before impact:
    # too late to turn away.
    text = FIG6.read_text().replace(
        "{north_m: 1500, east_m: 0, radius_m: 50}",
        "{north_m: 3000, east_m: 0, radius_m: 50, velocity_mps: {north: -40, east: 0}}",
    )
    mission = tmp_path / "ram.yaml"
    mission.write_text(text)
    assert main(["fly", str(mission), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "COLLISION: vehicle 1" in out and "inside obstacle 1" in out
    assert "all routes flown" not in out


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["fly", str(FIG6), "--time-limit-s", "nan"], "--time-limit-s"),
        (["fly", str(FIG6), "--gust-mps", "inf"], "--gust-mps"),
        # (An out-of-range base port too: a fleet that took the bad value stops there.)
        (["up", "--mission", str(FIG6), "--seed", "-1", "--base-port", "65535"], "--seed"),
        (["up", "--mission", str(FIG6), "--speedup", "inf", "--base-port", "65535"], "--speedup"),
    ],
)
def test_bad_numbers_on_the_command_line_are_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], option: str
) -> None:
    # These crashed with a traceback (a negative seed, a NaN time limit) or ran for ever.
    if args[0] == "fly":
        args = [*args, "--out", str(tmp_path), "--quiet"]
    assert main(args) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"simfleet: {option}: ")


def test_help_names_the_subcommand() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "simfleet.cli", "fly", "--help"], capture_output=True, text=True
    )
    assert result.returncode == 0 and "--compare-without-avoidance" in result.stdout
