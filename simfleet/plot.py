"""Draw flown tracks as the paper's Fig. 6: map view, east to the right, north up."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from numpy.typing import NDArray

from simfleet.flight import TRACK_COLUMNS
from simfleet.guidance import Waypoint
from simfleet.world import World

_NORTH = TRACK_COLUMNS.index("north_m")
_EAST = TRACK_COLUMNS.index("east_m")


def plot_tracks(
    path: Path,
    title: str,
    tracks: Mapping[int, NDArray[np.float64]],
    routes: Mapping[int, Sequence[Waypoint]],
    world: World,
    detection_range_m: float,
    default_acceptance_m: float,
    comparison: Mapping[int, NDArray[np.float64]] | None = None,
    comparison_label: str = "",
) -> None:
    """Write a PNG of every vehicle's path.

    Parameters
    ----------
    path : Path
        Output PNG.
    title : str
        Figure title.
    tracks : mapping of sysid to ndarray, shape (samples, len(TRACK_COLUMNS))
        The paths flown (solid).
    routes : mapping of sysid to waypoints
        Drawn as points with their acceptance circles.
    world : World
        Obstacles (at t = 0) with their detection circles, and targets.
    detection_range_m : float
        Proximity-sensor range: the detection circle is the obstacle radius plus this.
    default_acceptance_m : float
        Acceptance radius of waypoints that carry none.
    comparison : mapping of sysid to ndarray, optional
        Other paths (dashed), e.g. flown with avoidance switched off.
    comparison_label : str
        Legend text of the dashed paths.
    """
    # A bare Figure needs no GUI backend: headless, files only.
    fig = Figure(figsize=(7, 7))
    ax = fig.subplots()
    colours = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (sysid, track) in enumerate(sorted(tracks.items())):
        colour = colours[i % len(colours)]
        ax.plot(track[:, _EAST], track[:, _NORTH], "-", color=colour, label=f"UAV {sysid}")
        if comparison and sysid in comparison:
            other = comparison[sysid]
            ax.plot(other[:, _EAST], other[:, _NORTH], "--", color=colour, label=comparison_label)
        for wp in routes.get(sysid, ()):
            radius = wp.acceptance_radius_m or default_acceptance_m
            ax.add_patch(Circle((wp.east_m, wp.north_m), radius, fill=False, color=colour, lw=0.8))
            ax.plot(wp.east_m, wp.north_m, "o", color=colour, ms=4)
    obstacles = world.obstacles
    for n, e, r in zip(obstacles.north_m, obstacles.east_m, obstacles.radius_m, strict=True):
        ax.add_patch(Circle((e, n), r, color="black"))
        ax.add_patch(Circle((e, n), r + detection_range_m, fill=False, ls=":", color="black"))
    targets = world.targets
    for n, e, r in zip(targets.north_m, targets.east_m, targets.radius_m, strict=True):
        ax.add_patch(Circle((e, n), r, color="tab:red", alpha=0.25))
    if np.any(obstacles.velocity_north_mps) or np.any(obstacles.velocity_east_mps):
        ax.text(0.01, 0.01, "obstacles shown at t = 0", transform=ax.transAxes, fontsize=8)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title)
    ax.grid(True, lw=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
