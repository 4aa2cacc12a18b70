"""events.jsonl is an append-only, line-per-event log."""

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
    with EventLog(path) as log:  # a second writer appends, never truncates
        log.write(14.0, Detected(4, 1.0, (5.0, 6.0)))
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert lines[0] == {
        "t_s": 12.346,
        "kind": "Detected",
        "system_id": 2,
        "fitness": 0.25,
        "where": [1.0, 2.0],
    }
    assert lines[1]["fitness"] is None
    assert [r["system_id"] for r in lines] == [2, 3, 4]


def test_non_dataclass_events_are_refused() -> None:
    with pytest.raises(TypeError):
        event_record(0.0, {"kind": "x"})
