"""Command line of the ground station (`gcs`)."""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

from gcs.run_log import EVENTS_NAME, read_events
from gcs.search import SearchConfig
from gcs.search.config import STRATEGIES
from protocol.links.options import LinkOptionError, add_link_options, link_profile
from protocol.links.udp import parse_host_port
from protocol.mission_file import MissionFileError, MissionPlan, load_mission, load_plan
from protocol.node import Address
from protocol.signing import KeyFileError, SigningKey, key_option

T = TypeVar("T")

# The station, the fleet and the plots are imported by the command that runs them, not
# with this module: they cost a process several seconds of start-up (scipy, numba,
# matplotlib), which `--help` and a usage error should not pay.


class UsageError(Exception):
    """A user error: reported on one line, exit status 2."""


def _serve(args: argparse.Namespace) -> int:
    if args.resume is not None:
        plan, out = _resume_folder(args)
    elif args.mission is None:
        raise UsageError("serve: --mission FILE is required (or --resume DIR)")
    else:
        plan, out = _load(load_plan, args.mission), Path(args.out or DEFAULT_SERVE_OUT)
    if not 0 < args.wait_s < math.inf:
        raise UsageError(f"--wait-s: must be positive and finite, got {args.wait_s}")
    try:
        listen = parse_host_port(args.listen)
    except ValueError as exc:
        raise UsageError(f"--listen: {exc}") from None
    view = _http(args)
    key = _signing_key(args)
    from gcs.run_folder import write_results
    from gcs.serve import NoFleet, serve
    from gcs.web.live import ViewError

    async def main() -> int:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        result = await serve(
            plan,
            listen,
            out,
            wait_s=args.wait_s,
            on_listening=lambda a: print(f"gcs: listening on udp {a[0]}:{a[1]}", file=sys.stderr),
            stop=stop,
            view=view,
            signing_key=key,
            resume=args.resume is not None,
        )
        report = write_results(out, result.station, result.wall_time_s)
        print(json.dumps({k: report[k] for k in ("mission", "end_reason", "sim_time_s")}))
        for t in report["targets"]:
            print(f"  target at ({t['north_m']:.1f}, {t['east_m']:.1f}) m, "
                  f"pinpointed at {t['pinpointed_s']} s")  # fmt: skip
        print(f"wrote {out}/report.json, events.jsonl, flight.tlog, paths.png, plans/, ...")
        return _end_status(report)

    try:
        return asyncio.run(main())
    except NoFleet as exc:
        print(f"gcs: {exc}", file=sys.stderr)
        return 1
    except ViewError as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:
        raise UsageError(f"cannot listen on {args.listen}: {exc.strerror or exc}") from None


DEFAULT_SERVE_OUT = "runs/serve"


def _resume_folder(args: argparse.Namespace) -> tuple[MissionPlan, Path]:
    """The mission and folder of the killed run ``--resume DIR`` names; UsageError if bad."""
    from gcs.run_folder import MISSION_COPY

    folder = Path(args.resume)
    if not folder.is_dir():
        raise UsageError(f"--resume {folder}: no such folder")
    if args.out is not None and Path(args.out) != folder:
        raise UsageError(f"--out: a resumed run goes on in its folder ({folder})")
    events, copy = folder / EVENTS_NAME, folder / MISSION_COPY
    for needed in (events, copy):
        if not needed.is_file():
            raise UsageError(f"--resume {folder}: no {needed.name} (not a run folder?)")
    plan = _load(load_plan, str(copy))
    if args.mission is not None and Path(args.mission).read_bytes() != copy.read_bytes():
        raise UsageError(
            f"--resume {folder}: its run is of another mission ({copy}), not {args.mission}"
        )
    try:
        read_events(events)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return plan, folder


def _run(args: argparse.Namespace) -> int:
    mission = _load(load_mission, args.file)
    out = Path(args.out) if args.out else Path("runs") / mission.name
    if not 0 < args.speedup < math.inf:
        raise UsageError(f"--speedup: must be positive and finite, got {args.speedup}")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed: must be >= 0, got {args.seed}")
    try:
        link = link_profile(args)
    except LinkOptionError as exc:
        raise UsageError(str(exc)) from None
    view = _http(args)
    key = _signing_key(args)
    from gcs.launcher import format_score, run_lockstep, run_udp
    from gcs.serve import NoFleet
    from gcs.web.live import ViewError

    try:
        if args.lockstep:
            outcome = run_lockstep(
                mission, out, seed=args.seed, status=sys.stderr, view=view, signing_key=key,
                link=link, link_seed=args.link_seed,
            )  # fmt: skip
        else:
            if args.seed is not None:
                raise UsageError(
                    "--seed: only with --lockstep (the fleet process uses the mission's)"
                )
            try:
                outcome = run_udp(
                    mission, out, speedup=args.speedup, status=sys.stderr, view=view,
                    signing_key=key,
                    fleet_key_file=Path(args.signing_key_file) if key is not None else None,
                    link=link, link_seed=args.link_seed,
                )  # fmt: skip
            except NoFleet as exc:
                print(f"gcs: {exc}", file=sys.stderr)
                return 1
    except ViewError as exc:
        raise UsageError(str(exc)) from None
    print(format_score(outcome))
    written = "report.json, events.jsonl, flight.tlog, truth.json, paths.png, plans/, ..."
    if not (out / "truth.json").exists():
        written = (
            "report.json, events.jsonl, flight.tlog, paths.png, plans/, ..."
            " (no truth.json: the fleet did not write it)"
        )
    print(f"wrote {out}/{written}")
    return _end_status(outcome.report)


def _end_status(report: dict[str, Any]) -> int:
    """0 for a run that ended as the mission says; 1, with a line why, when the fleet was lost."""
    from gcs.serve import FLEET_EXITED, FLEET_SILENT
    from gcs.station import SIGNING_MISMATCH

    reason = report["end_reason"]
    if reason == SIGNING_MISMATCH:
        print(f"gcs: the run ended early ({reason}): {'; '.join(report['signing_notices'])}",
              file=sys.stderr)  # fmt: skip
        return 1
    if reason in (FLEET_SILENT, FLEET_EXITED):
        print(f"gcs: the run ended early ({reason}); the run folder holds what was known",
              file=sys.stderr)  # fmt: skip
        return 1
    return 0


def _replay(args: argparse.Namespace) -> int:
    from gcs.replay import Replay, ReplayError
    from gcs.web.server import ViewServer

    address = _http(args)
    assert address is not None
    try:
        replay = Replay(Path(args.run_dir))
    except ReplayError as exc:
        raise UsageError(str(exc)) from None
    try:
        server = ViewServer(replay, address).start()
    except OSError as exc:
        raise UsageError(f"--http {args.http}: {exc.strerror or exc}") from None
    print(replay.summary(), file=sys.stderr)
    print(f"view: {server.url}", flush=True)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0


def _campaign(args: argparse.Namespace) -> int:
    from gcs.campaign import (
        MISSION_NAME,
        CampaignError,
        CampaignSpec,
        load_spec,
        parse_strategies,
        prepare,
        run_campaign,
    )

    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers: must be >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler is not None:
        raise UsageError("--workers and --scheduler: choose one (the cluster has its own workers)")
    if args.runs is not None and args.runs < 1:
        raise UsageError(f"--runs: must be >= 1, got {args.runs}")
    if args.signing_key_file is not None and args.scheduler is not None:
        raise UsageError("--signing-key-file: not with --scheduler (the key is not sent out)")
    key = _signing_key(args)
    try:
        strategies = parse_strategies(args.strategies) if args.strategies else None
    except ValueError as exc:
        raise UsageError(f"--strategies: {exc}") from None
    try:
        if args.resume is not None:
            if args.file is not None or args.out is not None or strategies is not None:
                raise UsageError(
                    "--resume DIR: the folder holds the mission, strategies and seeds "
                    "(give only --runs to extend it, --workers or --scheduler)"
                )
            out = Path(args.resume)
            spec = load_spec(out)
            mission = _load(load_mission, str(out / MISSION_NAME))
            if args.runs is not None and args.runs > len(spec.seeds):
                first = spec.seeds[0] if spec.seeds else mission.search.seed
                spec.seeds = tuple(range(first, first + args.runs))
                (out / "campaign.json").write_text(json.dumps(spec.to_json(), indent=1) + "\n")
        else:
            if args.file is None:
                raise UsageError("give a mission FILE (or --resume DIR)")
            if args.runs is None:
                raise UsageError("--runs M: how many seeded runs per strategy")
            mission = _load(load_mission, args.file)
            out = Path(args.out) if args.out else Path("runs") / f"campaign-{mission.name}"
            first = mission.search.seed
            spec = CampaignSpec(
                mission.name,
                strategies or (mission.search.strategy,),
                tuple(range(first, first + args.runs)),
            )
            prepare(out, Path(args.file), mission, spec)
        outcome = run_campaign(
            mission, spec, out, workers=args.workers, scheduler=args.scheduler,
            run_folders=args.run_folders, progress=sys.stderr, signing_key=key,
        )  # fmt: skip
    except CampaignError as exc:
        raise UsageError(str(exc)) from None
    except KeyboardInterrupt:
        print(f"\ngcs: interrupted; finished runs are in {out}/campaign.csv "
              f"(continue: gcs campaign --resume {out})", file=sys.stderr)  # fmt: skip
        return 130
    print((out / "summary.md").read_text().split("\n\n", 2)[2].split("\n\n")[0])
    print(f"{outcome.ran} runs in {outcome.wall_time_s:.1f} s; wrote {out}/campaign.csv, "
          "summary.md, campaign.png")  # fmt: skip
    return 0


def _signing_key(args: argparse.Namespace) -> SigningKey | None:
    try:
        return key_option(
            args.signing_key_file, lambda text: print(f"gcs: warning: {text}", file=sys.stderr)
        )
    except KeyFileError as exc:
        raise UsageError(str(exc)) from None


def _add_signing(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--signing-key-file",
        metavar="FILE",
        help=f"MAVLink 2 signing: {what} (the file holds 64 hex digits or a passphrase, "
        "whose SHA-256 is the key, as MAVProxy's `signing key`)",
    )


def _http(args: argparse.Namespace) -> Address | None:
    """The ``--http HOST:PORT`` of the live view, or None."""
    if args.http is None:
        return None
    host, sep, port = args.http.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise UsageError(f"--http: expected HOST:PORT (port 0 picks a free one), got {args.http!r}")
    return host.strip("[]"), int(port)


def _add_http(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--http", metavar="HOST:PORT",
        help="serve the live view there (read-only; e.g. 127.0.0.1:8080, port 0 picks one)",
    )  # fmt: skip


def _load(loader: Callable[[str], T], path: str) -> T:
    try:
        loaded = loader(path)
    except MissionFileError as exc:
        raise UsageError(str(exc)) from None
    if isinstance(loaded, MissionPlan):
        ids = range(1, loaded.swarm.size + 1)
        for line in SearchConfig.from_mission(loaded.area, loaded.search, ids).coverage_warnings():
            print(f"gcs: warning: {path}: {line}", file=sys.stderr)
    return loaded


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gcs",
        description="MAVLink ground control station for the multi-UAV blind search.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    serve_cmd = commands.add_parser(
        "serve",
        help="run the search against whatever fleet speaks to the listen address",
        description=(
            "Run the central search of the mission against the vehicles heard on the listen "
            "address, until every known target is pinpointed and the area searched, or the "
            "mission's time limit (vehicle clock). Writes report.json, events.jsonl, paths.png."
        ),
    )
    serve_cmd.add_argument(
        "--mission", metavar="FILE", help="mission file (YAML); with --resume, optional"
    )
    serve_cmd.add_argument(
        "--listen", default="0.0.0.0:14550", metavar="HOST:PORT", help="default 0.0.0.0:14550"
    )
    serve_cmd.add_argument("--out", metavar="DIR", help=f"run folder (default {DEFAULT_SERVE_OUT})")
    serve_cmd.add_argument(
        "--resume",
        metavar="DIR",
        help=(
            "go on with the killed run in DIR: rebuild the search from its events.jsonl, "
            "read back each vehicle's mission, append to its logs"
        ),
    )
    serve_cmd.add_argument(
        "--wait-s", type=float, default=60.0, metavar="S", help="give up after S s of silence"
    )
    _add_http(serve_cmd)
    _add_signing(serve_cmd, "sign everything, obey only vehicles that sign with this key")
    serve_cmd.set_defaults(run=_serve)

    run_cmd = commands.add_parser(
        "run",
        help="start the fleet and the GCS together, run the mission, print the score",
        description=(
            "The one-line demo: start `simfleet up` for the mission as a child process and run "
            "the GCS against it over loopback UDP (or both in-process in lockstep), then stop "
            "the fleet and print each true target, the GCS's estimate and the error."
        ),
    )
    run_cmd.add_argument("file", metavar="FILE", help="mission file (YAML)")
    run_cmd.add_argument("--out", metavar="DIR", help="run folder (default runs/<mission name>)")
    run_cmd.add_argument(
        "--lockstep", action="store_true", help="in-process, no wall clock, deterministic"
    )
    run_cmd.add_argument(
        "--speedup", type=float, default=25.0, metavar="K", help="UDP run speedup (default 25)"
    )
    run_cmd.add_argument("--seed", type=int, metavar="S", help="override the seed (lockstep)")
    _add_http(run_cmd)
    _add_signing(run_cmd, "key the station and the fleet (the fleet process gets the file)")
    add_link_options(
        run_cmd,
        "every datagram the fleet sends and receives (the fleet process is given the "
        "options; with --lockstep, every link of the in-memory network, in simulated ms)",
    )
    run_cmd.set_defaults(run=_run)

    replay_cmd = commands.add_parser(
        "replay",
        help="serve a finished (or killed) run folder in the view, with a time slider",
        description=(
            "Rebuild a run from its flight.tlog and events.jsonl and serve it in the live "
            "view's page with a time slider, play/pause and speed; where the folder has "
            "truth.json (a `gcs run`), the true targets and obstacles are shown, marked as "
            "truth. Runs until interrupted."
        ),
    )
    replay_cmd.add_argument("run_dir", metavar="RUN_DIR", help="the run folder")
    replay_cmd.add_argument(
        "--http", default="127.0.0.1:8080", metavar="HOST:PORT",
        help="where to serve the page (default 127.0.0.1:8080; port 0 picks one)",
    )  # fmt: skip
    replay_cmd.set_defaults(run=_replay)

    camp = commands.add_parser(
        "campaign",
        help="run many seeded lockstep missions per strategy; table, summary and plot",
        description=(
            "Fly M seeded missions per strategy in lockstep (the full GCS and fleet, real "
            "MAVLink encoding over the in-memory link; seeds S..S+M-1 from the mission's "
            "search.seed; targets drawn per seed where the file says random_targets). Writes "
            "DIR/campaign.csv (a row per run, appended as each ends), summary.md and "
            "campaign.png (detection probability over time against the coverage bound). "
            "Local process pool by default; --scheduler runs on a Dask distributed cluster. "
            "A row is the same for a seed wherever it runs."
        ),
    )
    camp.add_argument("file", nargs="?", metavar="FILE", help="mission file (YAML)")
    camp.add_argument("--runs", type=int, metavar="M", help="seeded runs per strategy")
    camp.add_argument(
        "--strategies", metavar="LIST",
        help=f"comma-separated, of {','.join(STRATEGIES)} (default: the mission's)",
    )  # fmt: skip
    camp.add_argument(
        "--workers", type=int, metavar="W", help="local processes (default: one per core)"
    )
    camp.add_argument(
        "--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://10.0.0.5:8786"
    )
    camp.add_argument(
        "--out", metavar="DIR", help="campaign folder (default runs/campaign-<mission name>)"
    )
    camp.add_argument(
        "--resume", metavar="DIR", help="continue the campaign in DIR; finished seeds are kept"
    )
    camp.add_argument(
        "--run-folders", action="store_true",
        help="also write DIR/runs/<strategy>-<seed>/ (report, truth, events.jsonl; no plot)",
    )  # fmt: skip
    _add_signing(camp, "every run signs and verifies (measures the cost of signing)")
    camp.set_defaults(run=_campaign)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args))
    except UsageError as exc:
        print(f"gcs: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
