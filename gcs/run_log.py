"""The run folder's append-only decision log, ``events.jsonl``.

One JSON object per line: ``t_s`` (mission time, the vehicles' clock),
``kind`` (the event's type name) and the event's own fields. Every reading
and decision the GCS acted on goes here, in the order it acted.

A log belongs to one run, as ``report.json`` does: a new run in a folder
that holds a log already starts a new one, and keeps the old one aside as
``events.1.jsonl`` (then ``events.2.jsonl``, ...: numbers count up in the
order the runs were made), so nothing is lost and nothing is mixed. The one
exception is ``gcs serve --resume``, which goes on with the log of the run it
continues (:class:`EventLog` with ``append``).

Numbers are written exactly (Python's shortest round-trip form), not rounded: a
resumed station replays the readings it logged into its search
(:mod:`gcs.resume`), and a reading rounded to a millimetre or a fitness to three
decimals would rebuild another search.

A kill (even SIGKILL) loses at most the line being written: each line is flushed
to the operating system as it is written, and the operating system keeps what a
killed process wrote. There is no ``fsync`` per line: it guards only against the
machine itself going down, and costs a disk round trip (milliseconds) per line at
up to a few thousand lines per second of a lockstep run; the log is synced once,
when it is closed. :func:`read_events` drops the torn last line a kill can leave.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import fields, is_dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, TextIO

#: The log's name in a run folder.
EVENTS_NAME = "events.jsonl"


def event_record(t_s: float, event: Any) -> dict[str, Any]:
    """The JSON-ready record of a dataclass event at mission time ``t_s``."""
    if not is_dataclass(event) or isinstance(event, type):
        raise TypeError(f"not a dataclass event: {event!r}")
    return {"t_s": _jsonable(t_s), "kind": type(event).__name__, **_fields(event)}


def _fields(obj: Any) -> dict[str, Any]:
    # Field by field rather than dataclasses.asdict, which deep-copies every value
    # first: this runs for each of the thousands of lines a run logs.
    return {f.name: _jsonable(getattr(obj, f.name)) for f in fields(obj)}


class EventLog:
    """Writes one run's events to ``events.jsonl``, one flushed line each (see the module).

    Parameters
    ----------
    path : Path
        The log.
    append : bool
        Go on with the log at ``path`` (a resumed run): a torn last line is cut off
        first, so the next line starts on a line of its own. Otherwise an earlier
        run's log at ``path`` is kept aside first (:func:`set_aside`).
    """

    def __init__(self, path: Path, *, append: bool = False) -> None:
        self.path = path
        self.count = 0
        #: Bytes of a torn last line cut off when appending.
        self.torn_bytes = 0
        if append:
            self.torn_bytes = cut_torn_line(path)
            self._file: TextIO = path.open("a", encoding="utf-8")
        else:
            set_aside(path)
            self._file = path.open("x", encoding="utf-8")

    def write(self, t_s: float, event: Any) -> None:
        self._file.write(json.dumps(event_record(t_s, event), allow_nan=False) + "\n")
        self._file.flush()
        self.count += 1

    def close(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())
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


def read_events(path: Path) -> list[dict[str, Any]]:
    """The records of an ``events.jsonl``, oldest first; a torn last line is left out.

    A missing file has none. Only the last line can be torn (a kill mid-write); a
    line before it that is not a JSON object raises ``ValueError`` naming its number.
    """
    if not path.is_file():
        return []
    lines = path.read_bytes().split(b"\n")
    # The piece after the last newline is empty, or the torn line.
    records = []
    for number, line in enumerate(lines[:-1], start=1):
        try:
            record = json.loads(line)
        except ValueError:
            record = None
        if not isinstance(record, dict):
            raise ValueError(f"{path}: line {number} is not a JSON object")
        records.append(record)
    return records


def cut_torn_line(path: Path) -> int:
    """Truncate a log after its last newline; returns how many bytes were cut."""
    data = path.read_bytes()
    whole = data.rfind(b"\n") + 1
    if whole < len(data):
        with path.open("r+b") as file:
            file.truncate(whole)
    return len(data) - whole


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
        return value if math.isfinite(value) else None
    if isinstance(value, str | int | bool) or value is None:
        return value
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if is_dataclass(value) and not isinstance(value, type):
        return _fields(value)
    return str(value)
