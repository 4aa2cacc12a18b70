"""Command line of the simulated fleet (`simfleet`).

The I/O edge of simfleet: it reads mission files (through :mod:`protocol`),
turns them into the simulator's own inputs, and writes results. The vehicle
code it drives never sees a file or a mission object.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from protocol.mission_file import Mission, MissionFileError, load_mission
from simfleet.flight import Flight, fly_routes
from simfleet.guidance import Waypoint
from simfleet.model import discretise, puma_model
from simfleet.plot import plot_tracks
from simfleet.puma_data import load_puma_tables
from simfleet.sim import (
    DEFAULT_CONTROL_DT_S,
    DEFAULT_PHYSICS_SUBSTEPS,
    Fleet,
    StartPose,
    VehicleConfig,
)
from simfleet.track_io import write_track_csv
from simfleet.world import Obstacles, Targets, World


class UsageError(Exception):
    """A user error: reported on one line, exit status 2."""


def world_of(mission: Mission) -> World:
    """The simulator's world from a mission's ``world:`` section."""
    targets = mission.world.targets
    obstacles = mission.world.obstacles
    return World(
        targets=Targets(
            north_m=np.array([t.north_m for t in targets], dtype=np.float64),
            east_m=np.array([t.east_m for t in targets], dtype=np.float64),
            radius_m=np.array([t.radius_m for t in targets], dtype=np.float64),
        ),
        obstacles=Obstacles(
            north_m=np.array([o.north_m for o in obstacles], dtype=np.float64),
            east_m=np.array([o.east_m for o in obstacles], dtype=np.float64),
            radius_m=np.array([o.radius_m for o in obstacles], dtype=np.float64),
            velocity_north_mps=np.array([o.velocity_north_mps for o in obstacles]),
            velocity_east_mps=np.array([o.velocity_east_mps for o in obstacles]),
        ),
    )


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


def start_pose(mission: Mission, sysid: int, first: Waypoint) -> StartPose:
    """Vehicle `sysid` starts at the swarm entry, spaced east, heading for its first waypoint."""
    north = mission.swarm.entry.north_m
    east = mission.swarm.entry.east_m + (sysid - 1) * mission.swarm.spacing_m
    psi = math.atan2(first.east_m - east, first.north_m - north)
    return StartPose(north_m=north, east_m=east, altitude_m=mission.altitude_m, psi_rad=psi)


def fly_mission(
    mission: Mission, avoidance: bool, gust_mps: float, time_limit_s: float, quiet: bool
) -> tuple[Flight, list[int], VehicleConfig]:
    """Fly a mission's scripted routes headless; returns the flight and its sysids in order."""
    routes = scripted_routes(mission)
    sysids = list(routes)
    config = VehicleConfig(
        acceptance_radius_m=mission.search.acceptance_radius_m,
        scan_radius_m=mission.search.scan_radius_m,
        avoidance_enabled=avoidance,
    )
    dm = discretise(puma_model(load_puma_tables()), DEFAULT_CONTROL_DT_S, DEFAULT_PHYSICS_SUBSTEPS)
    fleet = Fleet(
        dm,
        world_of(mission),
        [start_pose(mission, s, routes[s][0]) for s in sysids],
        config,
        np.random.default_rng(mission.search.seed),
        gust_mps=gust_mps,
    )
    for vehicle, sysid in enumerate(sysids):
        fleet.set_route(vehicle, routes[sysid])
    label = "with" if avoidance else "without"

    def progress(time_s: float) -> None:
        print(f"simfleet fly: {label} avoidance: {time_s:.0f} s simulated", file=sys.stderr)

    flight = fly_routes(fleet, time_limit_s, progress=None if quiet else progress)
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
    time_limit_s = args.time_limit_s or mission.search.time_limit_s
    flight, sysids, config = fly_mission(mission, True, args.gust_mps, time_limit_s, args.quiet)
    comparison = None
    if args.compare_without_avoidance:
        other, _, _ = fly_mission(mission, False, args.gust_mps, time_limit_s, args.quiet)
        comparison = {s: other.track(i) for i, s in enumerate(sysids)}
    for i, sysid in enumerate(sysids):
        write_track_csv(out / f"track-{sysid}.csv", flight.track(i))
    routes = scripted_routes(mission)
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
    status = "all routes flown" if flight.finished else "time limit reached"
    print(
        f"{mission.name}: {status} after {end:.0f} s simulated, "
        f"{reached}/{planned} waypoints reached; wrote {out}/track-*.csv and {out}/tracks.png"
    )
    return 0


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
    return parser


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
