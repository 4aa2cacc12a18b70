"""gcs campaign: rows, the table file, statistics and the bound, usage errors (no flying)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from gcs.campaign import (
    COLUMNS,
    Progress,
    Task,
    parse_strategies,
    read_rows,
    row_of,
    sort_rows,
    write_rows,
)
from gcs.campaign_stats import TRIM_SPEED_MPS, Bound, bound_of, quantile, stats_of, summary_table
from gcs.cli import main
from gcs.score import TargetScore
from protocol.mission_file import load_plan

ROOT = Path(__file__).resolve().parents[2]


def _row(strategy: str, seed: int, detect: str = "10.00", pinned: str = "50.00") -> dict[str, str]:
    row = dict.fromkeys(COLUMNS, "")
    row.update(strategy=strategy, seed=str(seed), completed="true", first_detection_s=detect,
               all_pinpointed_s=pinned, max_error_m="1.00")  # fmt: skip
    return row


def test_parse_strategies() -> None:
    assert parse_strategies("paper, lawnmower,paper") == ("paper", "lawnmower")
    with pytest.raises(ValueError, match="unknown strategy 'spiral'"):
        parse_strategies("paper,spiral")
    with pytest.raises(ValueError):
        parse_strategies(" , ")


def test_row_matches_estimates_to_true_targets() -> None:
    report = {
        "complete": True,
        "end_reason": "complete",
        "sim_time_s": 900.0,
        "targets": [
            {"north_m": 2601.0, "east_m": 2900.0, "first_detected_s": 150.4},
            {"north_m": 100.0, "east_m": 100.0, "first_detected_s": 90.0},
        ],
        "distance_flown_m": {"1": 10.0, "2": 5.5},
        "waypoints_sent": {"1": 3, "2": 4},
    }
    truth = {"min_obstacle_clearance_m": {"1": 80.0, "2": 40.5, "3": None}}
    scores = [
        TargetScore(2600.0, 2900.0, 2601.0, 2900.0, 1.0, 190.0),
        TargetScore(3000.0, 500.0, None, None, None, None),
    ]
    row = row_of(Task("paper", 7), report, truth, scores)
    assert tuple(row) == COLUMNS
    assert row["first_detection_s"] == "90.00"  # the earliest estimate, whatever it matched
    assert row["detection_s"] == "150.40;"
    assert row["pinpoint_s"] == "190.00;"
    assert row["all_pinpointed_s"] == ""  # the second target was never found
    assert row["error_m"] == "1.00;" and row["max_error_m"] == ""
    assert row["distance_flown_m"] == "15.50" and row["waypoints"] == "7"
    assert row["min_clearance_m"] == "40.50"
    assert row["completed"] == "true" and row["targets"] == "2"


def test_table_survives_a_torn_last_line(tmp_path: Path) -> None:
    path = tmp_path / "campaign.csv"
    write_rows(path, [_row("paper", 1), _row("paper", 2)])
    with path.open("a") as f:
        f.write("paper,3,tr")  # killed mid-write
    rows = read_rows(path)
    assert [r["seed"] for r in rows] == ["1", "2"]
    assert path.read_text().endswith("\n")
    assert read_rows(tmp_path / "none.csv") == []


def test_sort_rows_by_strategy_order_then_seed() -> None:
    rows = [_row("random", 2), _row("paper", 10), _row("random", 1), _row("paper", 9)]
    got = [(r["strategy"], r["seed"]) for r in sort_rows(rows, ("paper", "random"))]
    assert got == [("paper", "9"), ("paper", "10"), ("random", "1"), ("random", "2")]


def test_paper_bound() -> None:
    bound = bound_of(load_plan(str(ROOT / "missions" / "paper.yaml")))
    assert bound.sweep_width_m == 1000.0  # 2 (scan 250 + target 250)
    assert bound.t_star_s == pytest.approx(16e6 / (4 * 1000.0 * TRIM_SPEED_MPS))
    b = Bound(100.0, 1, 1.0, 1.0)
    assert b.lawnmower(50.0) == 0.5 and b.lawnmower(300.0) == 1.0
    assert b.koopman(100.0) == pytest.approx(1 - math.exp(-1))


def test_quantiles_count_misses_as_late() -> None:
    assert quantile([1.0, 2.0, 3.0], 0.5) == 2.0
    assert quantile([1.0, 2.0, math.inf], 0.9) == math.inf
    assert math.isnan(quantile([], 0.5))
    rows = [_row("paper", 1, "10.00"), _row("paper", 2, "", ""), _row("paper", 3, "30.00")]
    st = stats_of(rows, "paper")
    assert st.runs == 3 and st.succeeded == 2 and st.detection_s[1] == math.inf
    table = summary_table(rows, ("paper", "random"), Bound(100.0, 1, 1.0, 1.0))
    assert "| paper | 3 | 100% | 67% | 30 / never | 0.30 |" in table
    assert "| random" not in table  # no runs, no line


def test_a_mission_without_targets_reports_n_a_not_0_percent_and_never() -> None:
    empty = [_row("paper", seed, "", "") | {"targets": "0"} for seed in (1, 2)]
    table = summary_table(empty, ("paper",), Bound(100.0, 1, 1.0, 1.0))
    assert "| paper | 2 | 100% | n/a | n/a | n/a | n/a | n/a |" in table
    assert "never" not in table and "inf" not in table and "| 0%" not in table
    # Runs without a target do not dilute those with one.
    mixed = [*empty, _row("paper", 3, "10.00") | {"targets": "1"}]
    st = stats_of(mixed, "paper")
    assert (st.runs, st.with_targets, st.succeeded, st.detection_s) == (3, 1, 1, [10.0])


def test_progress_plain_lines_and_estimate(tmp_path: Path) -> None:
    out = (tmp_path / "p.txt").open("w+")
    bar = Progress(total=4, done=1, stream=out, min_interval_s=0.0)
    bar.advance()
    bar.advance()
    bar.advance()
    out.seek(0)
    lines = out.read().splitlines()
    assert lines[0].startswith("campaign: [") and "2/4 runs" in lines[0] and "left" in lines[0]
    assert lines[-1].endswith("done") and "4/4 runs" in lines[-1]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["campaign", "missions/paper.yaml"], "--runs M"),
        (["campaign", "missions/paper.yaml", "--runs", "0"], "--runs: must be >= 1"),
        (["campaign", "missions/paper.yaml", "--runs", "2", "--strategies", "x"], "unknown"),
        (["campaign", "missions/paper.yaml", "--runs", "2", "--workers", "0"], "--workers"),
        (
            [
                "campaign",
                "missions/paper.yaml",
                "--runs",
                "1",
                "--workers",
                "2",
                "--scheduler",
                "tcp://127.0.0.1:1",
            ],
            "choose one",
        ),
        (["campaign", "missing.yaml", "--runs", "1"], "missing.yaml"),
        (["campaign", "--runs", "1"], "mission FILE"),
        (["campaign", "--resume", "RESUME"], "not a campaign folder"),
        (["campaign", "missions/paper.yaml", "--resume", "RESUME"], "--resume DIR"),
    ],
)
def test_usage_errors_are_one_line_exit_2(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    monkeypatch.chdir(ROOT)
    argv = [str(tmp_path) if a == "RESUME" else a for a in argv]
    assert main([*argv, "--out", str(tmp_path / "c")] if "--resume" not in argv else argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("gcs: ") and message in err and err.count("\n") == 1
    assert not (tmp_path / "c" / "campaign.csv").exists()


def test_existing_campaign_folder_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "campaign.json").write_text("{}")
    assert (
        main(["campaign", str(ROOT / "missions/paper.yaml"), "--runs", "1", "--out", str(tmp_path)])
        == 2
    )
    assert "already holds a campaign" in capsys.readouterr().err


def test_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["campaign", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--runs", "--strategies", "--workers", "--scheduler", "--out", "--resume"):
        assert flag in out
