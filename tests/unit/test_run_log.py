"""events.jsonl is an append-only, line-per-event log of one run."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import pytest

from gcs.run_log import EventLog, event_record


@dataclass(frozen=True)
class Detected:
    system_id: int
    fitness: float
    where: tuple[float, float]


def test_each_event_is_one_json_line_with_time_and_kind(tmp_path: Path) -> None:
    path = tmp_path / "events.jsonl"
    with EventLog(path) as log:
        log.write(12.34567, Detected(2, 0.25, (1.0, 2.0)))
        log.write(13.0, Detected(3, math.nan, (0.0, 0.0)))
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert lines[0] == {
        "t_s": 12.346,
        "kind": "Detected",
        "system_id": 2,
        "fitness": 0.25,
        "where": [1.0, 2.0],
    }
    assert lines[1]["fitness"] is None
    assert [r["system_id"] for r in lines] == [2, 3]


def test_a_new_run_starts_a_new_log_and_keeps_the_old_ones_aside(tmp_path: Path) -> None:
    # Logs were appended across runs into one file while report.json was overwritten.
    path = tmp_path / "events.jsonl"
    for run in (1, 2, 3):
        with EventLog(path) as log:
            log.write(float(run), Detected(run, 1.0, (0.0, 0.0)))
        assert sorted(f.name for f in tmp_path.iterdir())[-1] == "events.jsonl"

    def ids(name: str) -> list[int]:
        lines = (tmp_path / name).read_text().splitlines()
        return [json.loads(line)["system_id"] for line in lines]

    assert ids("events.jsonl") == [3]
    assert ids("events.1.jsonl") == [1]
    assert ids("events.2.jsonl") == [2]
    assert len(list(tmp_path.iterdir())) == 3


def test_non_dataclass_events_are_refused() -> None:
    with pytest.raises(TypeError):
        event_record(0.0, {"kind": "x"})
