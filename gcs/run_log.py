"""The run folder's append-only decision log, ``events.jsonl``.

One JSON object per line: ``t_s`` (mission time, the vehicles' clock),
``kind`` (the event's type name) and the event's own fields. Every reading
and decision the GCS acted on goes here, in the order it acted.

A log belongs to one run, as ``report.json`` does: a new run in a folder
that holds a log already starts a new one, and keeps the old one aside as
``events.1.jsonl`` (then ``events.2.jsonl``, ...: numbers count up in the
order the runs were made), so nothing is lost and nothing is mixed.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, is_dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, TextIO


def event_record(t_s: float, event: Any) -> dict[str, Any]:
    """The JSON-ready record of a dataclass event at mission time ``t_s``."""
    if not is_dataclass(event) or isinstance(event, type):
        raise TypeError(f"not a dataclass event: {event!r}")
    fields = {k: _jsonable(v) for k, v in asdict(event).items()}
    return {"t_s": round(t_s, 3), "kind": type(event).__name__, **fields}


class EventLog:
    """Writes one run's events to ``events.jsonl``; flushes per line so a crash loses nothing.

    An earlier run's log at ``path`` is kept aside first (:func:`set_aside`).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.count = 0
        set_aside(path)
        self._file: TextIO = path.open("x", encoding="utf-8")

    def write(self, t_s: float, event: Any) -> None:
        self._file.write(json.dumps(event_record(t_s, event), allow_nan=False) + "\n")
        self._file.flush()
        self.count += 1

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> EventLog:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def set_aside(path: Path) -> None:
    """Rename an existing log to the first free ``<stem>.<n><suffix>`` (n = 1, 2, ...)."""
    if not path.exists():
        return
    n = 1
    while (aside := path.with_name(f"{path.stem}.{n}{path.suffix}")).exists():
        n += 1
    path.rename(aside)


def _jsonable(value: Any) -> Any:
    if isinstance(value, float):
        return None if not math.isfinite(value) else round(value, 3)
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, str | int | bool) or value is None:
        return value
    return str(value)
