"""events.jsonl is an append-only, line-per-event log of one run."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import pytest

from gcs.run_log import EventLog, event_record, read_events


@dataclass(frozen=True)
class Detected:
    system_id: int
    fitness: float
    where: tuple[float, float]


def test_each_event_is_one_json_line_with_time_and_kind_numbers_exact(tmp_path: Path) -> None:
    # Numbers were rounded to 3 decimals: a resumed station replaying them rebuilt
    # another search (a fitness of 0.0004 read back as no detection).
    path = tmp_path / "events.jsonl"
    with EventLog(path) as log:
        log.write(12.34567, Detected(2, 0.0004, (1.0 / 3.0, 2.0)))
        log.write(13.0, Detected(3, math.nan, (0.0, 0.0)))
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert lines[0] == {
        "t_s": 12.34567,
        "kind": "Detected",
        "system_id": 2,
        "fitness": 0.0004,
        "where": [1.0 / 3.0, 2.0],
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


def write_torn_log(path: Path) -> None:
    with EventLog(path) as log:
        log.write(1.0, Detected(1, 1.0, (0.0, 0.0)))
        log.write(2.0, Detected(2, 1.0, (0.0, 0.0)))
    with path.open("a") as file:
        file.write('{"t_s": 3.0, "kind": "Detec')  # a kill mid-line


def test_the_reader_drops_a_torn_last_line(tmp_path: Path) -> None:
    path = tmp_path / "events.jsonl"
    write_torn_log(path)
    assert [r["system_id"] for r in read_events(path)] == [1, 2]
    assert read_events(tmp_path / "none.jsonl") == []


def test_a_bad_line_before_the_last_is_an_error_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "events.jsonl"
    path.write_text('{"t_s": 1.0}\nnot json\n{"t_s": 2.0}\n')
    with pytest.raises(ValueError, match="line 2"):
        read_events(path)


def test_appending_goes_on_with_the_log_after_cutting_a_torn_line(tmp_path: Path) -> None:
    path = tmp_path / "events.jsonl"
    write_torn_log(path)
    with EventLog(path, append=True) as log:
        assert log.torn_bytes == len('{"t_s": 3.0, "kind": "Detec')
        log.write(4.0, Detected(4, 1.0, (0.0, 0.0)))
    assert [r["system_id"] for r in read_events(path)] == [1, 2, 4]
    assert [p.name for p in tmp_path.iterdir()] == ["events.jsonl"]
