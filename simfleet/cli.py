"""Command line of the simulated fleet (`simfleet`).

The I/O edge of simfleet: it reads mission files (through :mod:`protocol`),
turns them into the simulator's own inputs, and writes results. The vehicle
code it drives never sees a file or a mission object.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import secrets
import sys
from collections.abc import Sequence
from pathlib import Path

from protocol.links.options import LinkOptionError, add_link_options, link_profile
from protocol.links.udp import parse_host_port
from protocol.mission_file import Mission, MissionFileError, load_mission
from protocol.signing import KeyFileError, key_option
from simfleet.fleet_host import FleetHost
from simfleet.flight import Flight, fly_routes
from simfleet.guidance import Waypoint
from simfleet.runtime import UpOptions, run_up
from simfleet.scenario import make_fleet, start_pose, world_of
from simfleet.sim import VehicleConfig
from simfleet.track_io import write_track_csv


class UsageError(Exception):
    """A user error: reported on one line, exit status 2."""


def scripted_routes(mission: Mission) -> dict[int, tuple[Waypoint, ...]]:
    """Each sysid's scripted ``waypoints:``, at the mission altitude."""
    routes = {
        sysid: tuple(Waypoint(p.north_m, p.east_m) for p in points)
        for sysid, points in sorted(mission.waypoints.items())
        if points
    }
    if not routes:
        raise UsageError(f"{mission.source}: waypoints: simfleet fly needs at least one route")
    return routes


def fly_mission(
    mission: Mission, avoidance: bool, gust_mps: float, time_limit_s: float, quiet: bool
) -> tuple[Flight, list[int], VehicleConfig]:
    """Fly a mission's scripted routes headless; returns the flight and its sysids in order."""
    routes = scripted_routes(mission)
    sysids = list(routes)
    fleet = make_fleet(
        mission,
        [start_pose(mission, s, (routes[s][0].north_m, routes[s][0].east_m)) for s in sysids],
        avoidance=avoidance,
        gust_mps=gust_mps,
    )
    config = fleet.config(0)
    for vehicle, sysid in enumerate(sysids):
        fleet.set_route(vehicle, routes[sysid])
    label = "with" if avoidance else "without"

    def progress(time_s: float) -> None:
        print(f"simfleet fly: {label} avoidance: {time_s:.0f} s simulated", file=sys.stderr)

    flight = fly_routes(
        fleet,
        time_limit_s,
        progress=None if quiet else progress,
        obstacles=world_of(mission).obstacles,
    )
    return flight, sysids, config


def _fly(args: argparse.Namespace) -> int:
    try:
        mission = load_mission(args.file)
    except MissionFileError as exc:
        raise UsageError(str(exc)) from None
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{out}: cannot create the output folder: {exc.strerror}") from None
    if args.time_limit_s is not None and not 0 < args.time_limit_s < math.inf:
        raise UsageError(f"--time-limit-s: must be positive and finite, got {args.time_limit_s}")
    if not 0 <= args.gust_mps < math.inf:
        raise UsageError(f"--gust-mps: must be >= 0 and finite, got {args.gust_mps}")
    time_limit_s = args.time_limit_s or mission.search.time_limit_s
    flight, sysids, config = fly_mission(mission, True, args.gust_mps, time_limit_s, args.quiet)
    comparison = None
    if args.compare_without_avoidance:
        other, _, _ = fly_mission(mission, False, args.gust_mps, time_limit_s, args.quiet)
        comparison = {s: other.track(i) for i, s in enumerate(sysids)}
    for i, sysid in enumerate(sysids):
        write_track_csv(out / f"track-{sysid}.csv", flight.track(i))
    routes = scripted_routes(mission)
    # matplotlib is imported here, by `simfleet fly` alone: `simfleet up` never plots.
    from simfleet.plot import plot_tracks

    plot_tracks(
        out / "tracks.png",
        title=mission.name,
        tracks={s: flight.track(i) for i, s in enumerate(sysids)},
        routes=routes,
        world=world_of(mission),
        detection_range_m=config.proximity_range_m,
        default_acceptance_m=config.acceptance_radius_m,
        comparison=comparison,
        comparison_label="without avoidance",
    )
    reached = len(flight.events)
    planned = sum(len(r) for r in routes.values())
    end = flight.tracks[-1, 0, 0]
    collisions = [
        f"vehicle {sysid} {-gap:.1f} m inside obstacle {k + 1}"
        for sysid, row in zip(sysids, flight.obstacle_clearance_m, strict=True)
        for k, gap in enumerate(row)
        if gap < 0.0
    ]
    if collisions:
        status = "COLLISION: " + ", ".join(collisions)
    else:
        status = "all routes flown" if flight.finished else "time limit reached"
    print(
        f"{mission.name}: {status} after {end:.0f} s simulated, "
        f"{reached}/{planned} waypoints reached; wrote {out}/track-*.csv and {out}/tracks.png"
    )
    if flight.obstacle_clearance_m.size:
        print(
            f"  closest approach to an obstacle's edge: {flight.obstacle_clearance_m.min():.1f} m"
        )
    return 1 if collisions else 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser, with one subcommand per job."""
    parser = argparse.ArgumentParser(
        prog="simfleet", description="Simulated fleet of Westland Puma helicopters."
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    fly = commands.add_parser(
        "fly",
        help="fly a mission's scripted waypoints headless and write tracks",
        description=(
            "Fly each vehicle's scripted `waypoints:` of a mission file with no ground "
            "station, as fast as the machine allows; write DIR/track-<sysid>.csv and "
            "DIR/tracks.png."
        ),
    )
    fly.add_argument("file", metavar="FILE", help="mission file (YAML)")
    fly.add_argument("--out", metavar="DIR", required=True, help="output folder")
    fly.add_argument(
        "--compare-without-avoidance",
        action="store_true",
        help="also fly with obstacle avoidance off and draw that path dashed (paper Fig. 6)",
    )
    fly.add_argument(
        "--time-limit-s",
        type=float,
        metavar="S",
        help="simulated seconds at most (default: the mission's search.time_limit_s)",
    )
    fly.add_argument(
        "--gust-mps",
        type=float,
        default=0.0,
        metavar="M/S",
        help="turbulence: random body-velocity kick per control period, seeded by search.seed",
    )
    fly.add_argument("--quiet", action="store_true", help="no progress messages")
    fly.set_defaults(run=_fly)

    up = commands.add_parser(
        "up",
        help="run the fleet as MAVLink 2 systems on UDP until interrupted",
        description=(
            "Run N simulated Pumas in the mission's world, each a MAVLink 2 system "
            "(system id i, component 1) listening on UDP base_port + i and answering every "
            "peer it hears from; telemetry also goes to each --out. Any MAVLink tool can "
            "connect, e.g. `mavproxy.py --master udpout:127.0.0.1:14601`."
        ),
    )
    up.add_argument("--mission", metavar="FILE", required=True, help="mission file (YAML)")
    up.add_argument("--n", type=int, metavar="N", help="vehicles (default: the mission's swarm)")
    up.add_argument(
        "--speedup", type=float, default=1.0, metavar="K", help="simulated s per wall s (1)"
    )
    up.add_argument("--base-port", type=int, default=14600, metavar="P", help="default 14600")
    up.add_argument(
        "--bind", default="127.0.0.1", metavar="HOST", help="address to listen on (127.0.0.1)"
    )
    up.add_argument(
        "--out",
        action="append",
        metavar="HOST:PORT",
        help="also send to this address (repeatable; default 127.0.0.1:14550)",
    )
    up.add_argument("--seed", type=int, metavar="S", help="run seed (default: the mission's)")
    up.add_argument(
        "--ids",
        metavar="LIST",
        help="host only these ids of the swarm (1..N), e.g. 4 or 1,2,3 (a fleet over processes)",
    )
    up.add_argument("--truth-out", metavar="FILE", help="write truth.json here on exit")
    up.add_argument(
        "--signing-key-file",
        metavar="FILE",
        help="sign everything and obey only messages signed with this key (64 hex digits "
        "or a passphrase, whose SHA-256 is the key)",
    )
    up.add_argument(
        "--accept-signing-setup",
        action="store_true",
        help="without a key, take the first key a SETUP_SIGNING brings (trust on first use)",
    )
    up.add_argument("--quiet", action="store_true", help="no endpoint list or status lines")
    add_link_options(up, "every datagram the fleet sends and receives")
    up.set_defaults(run=_up)
    return parser


def _up(args: argparse.Namespace) -> int:
    try:
        mission = load_mission(args.mission)
    except MissionFileError as exc:
        raise UsageError(str(exc)) from None
    if args.n is not None and not 1 <= args.n <= 250:
        raise UsageError(f"--n: must be between 1 and 250, got {args.n}")
    if not 0 < args.speedup < math.inf:
        raise UsageError(f"--speedup: must be positive and finite, got {args.speedup}")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed: must be >= 0, got {args.seed}")
    try:
        link = link_profile(args)
    except LinkOptionError as exc:
        raise UsageError(str(exc)) from None
    outputs = []
    for text in args.out or ["127.0.0.1:14550"]:
        try:
            outputs.append(parse_host_port(text))
        except ValueError as exc:
            raise UsageError(f"--out {text}: {exc}") from None
    ids = None
    if args.ids:
        try:
            ids = sorted({int(x) for x in args.ids.split(",")})
        except ValueError:
            raise UsageError(
                f"--ids: expected a comma-separated list of ids, got {args.ids!r}"
            ) from None
        size = args.n or mission.swarm.size
        if not all(1 <= i <= size for i in ids):
            raise UsageError(
                f"--ids: ids must be between 1 and the swarm size {size} "
                f"(--n, default the mission's swarm.size), got {args.ids!r}"
            )
    highest_id = max(ids) if ids else args.n or mission.swarm.size
    if not 0 < args.base_port <= 65535 - highest_id:
        raise UsageError(f"--base-port: out of range: {args.base_port}")
    try:
        key = key_option(args.signing_key_file, _warn)
    except KeyFileError as exc:
        raise UsageError(str(exc)) from None
    # A random board serial per process: two processes hosting the same id answer
    # AUTOPILOT_VERSION with different uids, so a station can tell them apart.
    host = FleetHost(mission, args.n, args.seed, ids, board_serial=secrets.randbits(32))
    options = UpOptions(
        speedup=args.speedup,
        bind_host=args.bind,
        base_port=args.base_port,
        outputs=tuple(outputs),
        truth_out=Path(args.truth_out) if args.truth_out else None,
        quiet=args.quiet,
        signing_key=key,
        accept_signing_setup=args.accept_signing_setup,
        link=link,
        link_seed=host.seed if args.link_seed is None else args.link_seed,
    )
    try:
        status = run_up(host, options)
    except OSError as exc:
        raise UsageError(
            f"cannot open UDP {args.bind}:{args.base_port}+i: {exc.strerror}"
        ) from None
    # Sockets are closed and truth.json written: end now. The interpreter's own
    # teardown (numba, scipy, numpy) takes 0.5-1.8 s here, past the second the
    # stop is allowed; nothing left needs it.
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


def _warn(text: str) -> None:
    print(f"simfleet: warning: {text}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `simfleet` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args))
    except UsageError as exc:
        print(f"simfleet: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
