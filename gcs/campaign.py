"""``gcs campaign``: many seeded lockstep missions per strategy, and their statistics.

Each run is one :func:`gcs.launcher.fly_lockstep` (the full ground station
and the fleet as MAVLink nodes on the in-memory link, every message encoded),
a pure function of the mission, the strategy and the seed; so a row is the
same wherever it is computed: inline (one worker), in a local process pool,
or on a Dask distributed cluster. The campaign folder holds:

- ``campaign.json``: what the campaign is (mission name, strategies, seeds);
- ``mission.yaml``: a copy of the mission file, which ``--resume`` reads;
- ``campaign.csv``: one row per finished run, appended (and flushed) as each
  run ends, so a killed campaign loses only the runs in flight; sorted by
  strategy and seed once the campaign is complete;
- ``summary.md`` and ``campaign.png``: the statistics, against the
  coverage bound (:mod:`gcs.campaign_stats`).

Per-run folders (``runs/<strategy>-<seed>/`` with ``report.json``,
``truth.json``, ``events.jsonl`` and ``flight.tlog``, never ``paths.png``) only with
``run_folders=True``: a campaign is about the table, and the event log is
about a third of a run's cost.

Only the launcher hosts the fleet; this module hands it the mission object
and never looks at the mission's world.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TextIO

from gcs.run_log import event_record
from gcs.search.config import STRATEGIES
from gcs.tlog import TLOG_NAME, TlogWriter, lockstep_stamp
from protocol.mission_file import Mission
from protocol.signing import SigningKey

#: The columns of ``campaign.csv``; lists (one entry per true target, in the
#: truth's order) are joined with ``;``, a missing value is empty.
COLUMNS = (
    "strategy",
    "seed",
    "completed",
    "end_reason",
    "sim_time_s",
    "targets",
    "first_detection_s",
    "detection_s",
    "pinpoint_s",
    "all_pinpointed_s",
    "error_m",
    "max_error_m",
    "distance_flown_m",
    "waypoints",
    "min_clearance_m",
    "min_separation_m",
)

CSV_NAME = "campaign.csv"
SPEC_NAME = "campaign.json"
MISSION_NAME = "mission.yaml"


class CampaignError(Exception):
    """A campaign cannot start or resume (reported on one line by the CLI)."""


@dataclass(frozen=True)
class Task:
    strategy: str
    seed: int


@dataclass(frozen=True)
class RunResult:
    """What a worker sends back: the CSV row, and the run folder's content if asked."""

    row: dict[str, str]
    wall_time_s: float
    report: dict[str, Any] | None = None
    truth: dict[str, Any] | None = None
    events_jsonl: str | None = None
    flight_tlog: bytes | None = None


@dataclass
class CampaignSpec:
    mission_name: str
    strategies: tuple[str, ...]
    seeds: tuple[int, ...]

    def tasks(self) -> list[Task]:
        return [Task(s, seed) for s in self.strategies for seed in self.seeds]

    def to_json(self) -> dict[str, Any]:
        return {
            "mission": self.mission_name,
            "strategies": list(self.strategies),
            "seeds": list(self.seeds),
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> CampaignSpec:
        return cls(str(data["mission"]), tuple(data["strategies"]), tuple(data["seeds"]))


def parse_strategies(text: str) -> tuple[str, ...]:
    """``paper,lawnmower`` -> ("paper", "lawnmower"); unknown names raise ValueError."""
    names = tuple(dict.fromkeys(s.strip() for s in text.split(",") if s.strip()))
    if not names:
        raise ValueError("no strategy given")
    bad = [s for s in names if s not in STRATEGIES]
    if bad:
        raise ValueError(f"unknown strategy {bad[0]!r} (choose from {', '.join(STRATEGIES)})")
    return names


# -- one run ------------------------------------------------------------------------


def run_one(
    mission: Mission, task: Task, keep: bool = False, signing_key: SigningKey | None = None
) -> RunResult:
    """Fly one seeded mission with one strategy in lockstep; the worker's entry point."""
    from gcs.launcher import fly_lockstep, score_report  # hosts the fleet (simfleet)

    mission = replace(mission, search=replace(mission.search, strategy=task.strategy))
    buffer: io.StringIO | None = io.StringIO() if keep else None

    def log(t_s: float, event: Any) -> None:
        assert buffer is not None
        buffer.write(json.dumps(event_record(t_s, event), allow_nan=False) + "\n")

    tlog = TlogWriter(io.BytesIO(), lockstep_stamp) if keep else None
    flight = fly_lockstep(
        mission, seed=task.seed, on_event=log if keep else None, packet_log=tlog,
        signing_key=signing_key,
    )  # fmt: skip
    report = flight.station.report(flight.wall_time_s)
    scores = score_report(report, flight.truth, flight.station.plan)
    row = row_of(task, report, flight.truth, scores)
    if not keep:
        return RunResult(row, flight.wall_time_s)
    assert buffer is not None and tlog is not None
    return RunResult(
        row, flight.wall_time_s, report, flight.truth, buffer.getvalue(), tlog.getvalue()
    )


def row_of(
    task: Task, report: dict[str, Any], truth: dict[str, Any], scores: Sequence[Any]
) -> dict[str, str]:
    """The CSV row of a run (strings; empty for a missing value)."""
    detected_at = {(t["north_m"], t["east_m"]): t["first_detected_s"] for t in report["targets"]}
    detection = [
        None if s.error_m is None else detected_at.get((s.estimate_north_m, s.estimate_east_m))
        for s in scores
    ]
    pinpoint = [s.pinpointed_s for s in scores]
    errors = [s.error_m for s in scores]
    firsts = [t["first_detected_s"] for t in report["targets"]]
    clearances = [c for c in truth.get("min_obstacle_clearance_m", {}).values() if c is not None]
    all_pinned = bool(scores) and all(p is not None for p in pinpoint)
    return {
        "strategy": task.strategy,
        "seed": str(task.seed),
        "completed": str(bool(report["complete"])).lower(),
        "end_reason": str(report["end_reason"]),
        "sim_time_s": _num(report["sim_time_s"]),
        "targets": str(len(scores)),
        "first_detection_s": _num(min(firsts) if firsts else None),
        "detection_s": ";".join(_num(v) for v in detection),
        "pinpoint_s": ";".join(_num(v) for v in pinpoint),
        "all_pinpointed_s": _num(max(p for p in pinpoint if p is not None) if all_pinned else None),
        "error_m": ";".join(_num(v) for v in errors),
        "max_error_m": _num(max(errors) if errors and None not in errors else None),
        "distance_flown_m": _num(sum(report["distance_flown_m"].values())),
        "waypoints": str(sum(report["waypoints_sent"].values())),
        "min_clearance_m": _num(min(clearances) if clearances else None),
        "min_separation_m": _num(truth.get("min_vehicle_separation_m")),
    }


def _num(value: float | None) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return f"{float(value):.2f}"


# -- the campaign folder --------------------------------------------------------------


def read_rows(path: Path) -> list[dict[str, str]]:
    """The finished rows of ``campaign.csv``; a torn last line (a kill mid-write) is cut off."""
    if not path.exists():
        return []
    text = path.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
        path.write_text(text, encoding="utf-8")
    reader = csv.DictReader(io.StringIO(text))
    if reader.fieldnames is not None and tuple(reader.fieldnames) != COLUMNS:
        raise CampaignError(f"{path}: not a campaign table (columns {reader.fieldnames})")
    return [row for row in reader if None not in row.values()]


def _csv_line(row: dict[str, str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([row[c] for c in COLUMNS])
    return buf.getvalue()


def write_rows(path: Path, rows: Iterable[dict[str, str]]) -> None:
    """Write the whole table at once (atomic replace)."""
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", encoding="utf-8") as f:
        f.write(",".join(COLUMNS) + "\n")
        for row in rows:
            f.write(_csv_line(row))
    tmp.replace(path)


def sort_rows(rows: Iterable[dict[str, str]], strategies: Sequence[str]) -> list[dict[str, str]]:
    order = {s: i for i, s in enumerate(strategies)}
    return sorted(rows, key=lambda r: (order.get(r["strategy"], len(order)), int(r["seed"])))


# -- executors ------------------------------------------------------------------------

Submit = Callable[[Task], Any]


def _run_inline(
    mission: Mission, tasks: Sequence[Task], keep: bool, signing_key: SigningKey | None
) -> Iterator[RunResult]:
    for task in tasks:
        yield run_one(mission, task, keep, signing_key)


def _run_pool(
    mission: Mission,
    tasks: Sequence[Task],
    keep: bool,
    workers: int,
    signing_key: SigningKey | None,
) -> Iterator[RunResult]:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending: set[Future[RunResult]] = set()
        queue = list(tasks)
        try:
            # Keep a few tasks queued per worker (not all: a kill loses only those in flight).
            while queue or pending:
                while queue and len(pending) < 2 * workers:
                    pending.add(pool.submit(run_one, mission, queue.pop(0), keep, signing_key))
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield future.result()
        finally:
            for future in pending:
                future.cancel()


def _run_dask(
    mission: Mission, tasks: Sequence[Task], keep: bool, address: str
) -> Iterator[RunResult]:
    from dask.distributed import Client, as_completed

    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise CampaignError(f"--scheduler {address}: cannot connect ({exc})") from None
    try:
        scattered = client.scatter(mission, broadcast=True)
        futures = [
            client.submit(run_one, scattered, task, keep, pure=False, retries=1) for task in tasks
        ]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()


# -- progress -------------------------------------------------------------------------


@dataclass
class Progress:
    """A progress bar with a time-left estimate on a TTY; plain lines (every few s) otherwise."""

    total: int
    done: int = 0
    stream: TextIO | None = field(default_factory=lambda: sys.stderr)
    min_interval_s: float = 2.0
    _start: float = field(default_factory=time.monotonic)
    _session_done: int = 0
    _last: float = -math.inf

    def advance(self) -> None:
        self.done += 1
        self._session_done += 1
        self.show()

    def line(self) -> str:
        elapsed = time.monotonic() - self._start
        left = self.total - self.done
        rate = self._session_done / elapsed if elapsed > 0 else 0.0
        eta = (
            f"~{_duration(left / rate)} left" if rate > 0 and left else ("done" if not left else "")
        )
        width = 30
        filled = round(width * self.done / self.total) if self.total else width
        return (
            f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs, "
            f"{60 * rate:.1f} runs/min, elapsed {_duration(elapsed)}, {eta}"
        )

    def show(self, force: bool = False) -> None:
        if self.stream is None:
            return
        now = time.monotonic()
        tty = self.stream.isatty()
        final = self.done >= self.total
        if not (force or final or tty or now - self._last >= self.min_interval_s):
            return
        self._last = now
        if tty:
            self.stream.write("\r" + self.line() + ("\n" if final else ""))
        else:
            self.stream.write("campaign: " + self.line() + "\n")
        self.stream.flush()


def _duration(seconds: float) -> str:
    s = round(seconds)
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    return f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s"


# -- the campaign ---------------------------------------------------------------------


@dataclass
class CampaignOutcome:
    out_dir: Path
    rows: list[dict[str, str]]
    ran: int
    wall_time_s: float


def prepare(out_dir: Path, mission_file: Path, mission: Mission, spec: CampaignSpec) -> None:
    """Create a new campaign folder (refusing one that already holds a campaign)."""
    if (out_dir / SPEC_NAME).exists() or (out_dir / CSV_NAME).exists():
        raise CampaignError(
            f"{out_dir} already holds a campaign: --resume {out_dir}, or another --out"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / MISSION_NAME).write_bytes(mission_file.read_bytes())
    (out_dir / SPEC_NAME).write_text(json.dumps(spec.to_json(), indent=1) + "\n")


def load_spec(out_dir: Path) -> CampaignSpec:
    path = out_dir / SPEC_NAME
    try:
        return CampaignSpec.from_json(json.loads(path.read_text()))
    except FileNotFoundError:
        raise CampaignError(
            f"--resume {out_dir}: no {SPEC_NAME} there (not a campaign folder)"
        ) from None
    except (ValueError, KeyError, TypeError) as exc:
        raise CampaignError(f"{path}: unreadable ({exc})") from None


def run_campaign(
    mission: Mission,
    spec: CampaignSpec,
    out_dir: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    run_folders: bool = False,
    progress: TextIO | None = sys.stderr,
    signing_key: SigningKey | None = None,
) -> CampaignOutcome:
    """Run every (strategy, seed) of ``spec`` not yet in ``out_dir/campaign.csv``, then
    write ``summary.md`` and ``campaign.png``. With ``signing_key`` every run signs and
    verifies (local workers only: the key is not sent to a cluster)."""
    from gcs.campaign_stats import write_summary  # matplotlib: only when it is needed

    csv_path = out_dir / CSV_NAME
    rows = read_rows(csv_path)
    if not csv_path.exists():
        write_rows(csv_path, [])
    done = {(r["strategy"], int(r["seed"])) for r in rows}
    todo = [t for t in spec.tasks() if (t.strategy, t.seed) not in done]
    wanted = {(t.strategy, t.seed) for t in spec.tasks()}
    bar = Progress(total=len(wanted), done=len(done & wanted), stream=progress)
    bar.show(force=True)
    if scheduler is not None:
        if signing_key is not None:
            raise CampaignError("--signing-key-file: not with --scheduler (the key stays here)")
        results = _run_dask(mission, todo, run_folders, scheduler)
    elif (workers or os.cpu_count() or 1) <= 1 or len(todo) <= 1:
        results = _run_inline(mission, todo, run_folders, signing_key)
    else:
        results = _run_pool(mission, todo, run_folders, workers or os.cpu_count() or 1, signing_key)
    start = time.monotonic()
    ran = 0
    with csv_path.open("a", encoding="utf-8") as table:
        for result in results:
            table.write(_csv_line(result.row))
            table.flush()
            rows.append(result.row)
            ran += 1
            if result.report is not None:
                _write_run_folder(out_dir, result)
            bar.advance()
    wall = time.monotonic() - start
    rows = sort_rows(rows, spec.strategies)
    if {(r["strategy"], int(r["seed"])) for r in rows} >= wanted:
        write_rows(csv_path, rows)
    write_summary(out_dir, mission, spec, rows)
    return CampaignOutcome(out_dir, rows, ran, wall)


def _write_run_folder(out_dir: Path, result: RunResult) -> None:
    folder = out_dir / "runs" / f"{result.row['strategy']}-{result.row['seed']}"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "report.json").write_text(json.dumps(result.report, indent=1) + "\n")
    (folder / "truth.json").write_text(json.dumps(result.truth, indent=1) + "\n")
    (folder / "events.jsonl").write_text(result.events_jsonl or "")
    (folder / TLOG_NAME).write_bytes(result.flight_tlog or b"")
