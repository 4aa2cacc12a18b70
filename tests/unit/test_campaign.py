"""gcs campaign: rows, the table file, statistics and the bound, usage errors (no flying)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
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
from gcs.campaign_stats import (
    bootstrap_interval,
    bound_of,
    koopman,
    perfect_sweep,
    quantile,
    rank_table,
    rank_test,
    stats_of,
    summary_table,
)
from gcs.cli import main
from gcs.score import TargetScore
from gcs.search.bounds import CoverageBound
from gcs.search.config import STRATEGIES, TRIM_SPEED_MPS
from protocol.mission_file import Area, load_plan

ROOT = Path(__file__).resolve().parents[2]


def _row(
    strategy: str, seed: int, detect: str = "10.00", pinned: str = "50.00", error: str = "1.00"
) -> dict[str, str]:
    row = dict.fromkeys(COLUMNS, "")
    row.update(strategy=strategy, seed=str(seed), completed="true", targets="1",
               first_detection_s=detect, detection_s=detect, pinpoint_s=pinned,
               all_pinpointed_s=pinned, error_m=error if pinned else "",
               max_error_m=error if pinned else "")  # fmt: skip
    return row


def test_parse_strategies() -> None:
    assert parse_strategies("paper, lawnmower,paper") == ("paper", "lawnmower")
    with pytest.raises(ValueError, match="unknown strategy 'spiral'"):
        parse_strategies("paper,spiral")
    with pytest.raises(ValueError):
        parse_strategies(" , ")
    # The names come from the strategy registry: one registered later is accepted.
    assert parse_strategies(",".join(STRATEGIES)) == STRATEGIES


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
    assert perfect_sweep(50.0, 100.0) == 0.5 and perfect_sweep(300.0, 100.0) == 1.0
    assert koopman(100.0, 100.0) == pytest.approx(1 - math.exp(-1))


# A 10 m square swept at 1 m2/s from its centre: T* = 100 s, the bound's median 49.2 s
# (the start sees pi / 4 m2, then the sweep: pi / 4 + t = 50).
TINY = CoverageBound(Area((0.0, 10.0), (0.0, 10.0)), ((5.0, 5.0),), 1, 1.0, 1.0)


def test_quantiles_count_misses_as_late() -> None:
    assert quantile([1.0, 2.0, 3.0], 0.5) == 2.0
    assert quantile([1.0, 2.0, math.inf], 0.9) == math.inf
    assert math.isnan(quantile([], 0.5))
    rows = [_row("paper", 1, "10.00"), _row("paper", 2, "", ""), _row("paper", 3, "30.00")]
    st = stats_of(rows, "paper")
    assert st.runs == 3 and st.succeeded == 2 and st.detection_s[1] == math.inf
    table = summary_table(rows, ("paper", "random"), TINY)
    line = "| paper | 3 | 100% | 67% | 30 [10, never] | never [10, never] | 0.30 | 0.61 | never |"
    assert line in table
    assert "| random" not in table  # no runs, no line


def test_a_mission_without_targets_reports_n_a_not_0_percent_and_never() -> None:
    empty = [_row("paper", seed, "", "") | {"targets": "0"} for seed in (1, 2)]
    table = summary_table(empty, ("paper",), TINY)
    assert "| paper | 2 | 100% " + "| n/a " * 9 + "|" in table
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


def test_bootstrap_interval_covers_the_true_median_about_95_times_in_100() -> None:
    # Exponential first detections (median 100 ln 2 s), 60 runs per campaign, 300 campaigns.
    rng = np.random.default_rng(3)
    true_median_s = 100.0 * math.log(2.0)
    hits = 0
    for _ in range(300):
        low, high = bootstrap_interval(list(rng.exponential(100.0, 60)), 0.5, resamples=500)
        hits += low <= true_median_s <= high
    assert 0.90 <= hits / 300 <= 0.99


def test_bootstrap_interval_is_seeded_and_keeps_never() -> None:
    values = [30.0, 50.0, 70.0, math.inf, math.inf, 20.0, 90.0, math.inf]
    assert bootstrap_interval(values, 0.5) == bootstrap_interval(values, 0.5)
    low, high = bootstrap_interval(values, 0.9)
    assert high == math.inf and low <= quantile(values, 0.9)
    assert all(math.isnan(v) for v in bootstrap_interval([], 0.5))


def test_rank_test_tells_a_faster_strategy_from_a_like_one() -> None:
    rng = np.random.default_rng(4)
    fast = [_row("fast", i, f"{t:.2f}") for i, t in enumerate(rng.exponential(60.0, 40))]
    like = [_row("like", i, f"{t:.2f}") for i, t in enumerate(rng.exponential(60.0, 40))]
    slow = [_row("slow", i, f"{t:.2f}") for i, t in enumerate(90.0 + rng.exponential(60.0, 40))]
    slow[0]["first_detection_s"] = ""  # never detected: ranks last
    rows = fast + like + slow
    against_slow = rank_test(stats_of(rows, "fast"), stats_of(rows, "slow"))
    assert against_slow.p_value < 0.01 and against_slow.earlier == "fast"
    assert rank_test(stats_of(rows, "fast"), stats_of(rows, "like")).p_value > 0.01
    table = rank_table(rows, ("fast", "like", "slow"))
    assert table.count("\n") == 2 + 3  # head, rule, three pairs
    assert "| fast | slow |" in table and "| like | slow |" in table


def test_cep_counts_every_pinpointed_target_and_only_those() -> None:
    rows = [_row("paper", i, "10.00", "50.00", f"{e:.2f}") for i, e in enumerate(range(1, 11))]
    rows.append(_row("paper", 11, "10.00", "", "900.00"))  # matched, never pinpointed
    st = stats_of(rows, "paper")
    assert sorted(st.pinpoint_error_m) == [float(e) for e in range(1, 11)]
    assert "| 5.0 / 9.0 |" in summary_table(rows, ("paper",), TINY)
