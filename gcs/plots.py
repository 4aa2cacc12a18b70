"""``paths.png``: one panel per UAV, as the paper's Fig. 11; past 8 UAVs one overview panel.

Each panel shows the vehicle's flight path, the waypoints the GCS sent it,
the GCS's target estimates and, when the caller has it (the launcher behind
``gcs run`` does, from ``truth.json``), the true targets and obstacles.
Axes are east (horizontal) and north (vertical), metres. Past
:data:`PANELS_UP_TO` vehicles a panel each is unreadable, so the figure is one
overview: every track, the searched ground and the estimates.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

#: Up to this many vehicles, a panel each; past it, one overview panel.
PANELS_UP_TO = 8


@dataclass(frozen=True)
class VehiclePath:
    system_id: int
    track_ne: Sequence[tuple[float, float]]
    waypoints_ne: Sequence[tuple[float, float]]


@dataclass(frozen=True)
class Disc:
    """A circle on the map: north, east and radius in metres."""

    north_m: float
    east_m: float
    radius_m: float


def plot_paths(
    out_png: Path,
    title: str,
    area_north_m: tuple[float, float],
    area_east_m: tuple[float, float],
    paths: Sequence[VehiclePath],
    estimates_ne: Sequence[tuple[float, float]],
    true_targets: Sequence[Disc] = (),
    true_obstacles: Sequence[Disc] = (),
    searched: NDArray[np.bool_] | None = None,
) -> None:
    """Draw one panel per vehicle (an overview past :data:`PANELS_UP_TO`) to ``out_png``.

    ``searched`` is the searched ground, cells over the area with rows from its
    south edge, drawn on the overview.
    """
    if len(paths) > PANELS_UP_TO:
        _plot_overview(
            out_png, title, area_north_m, area_east_m, paths, estimates_ne,
            true_targets, true_obstacles, searched,
        )  # fmt: skip
        return
    # matplotlib is imported here, not with the module: it costs a station's or a
    # campaign's process about a second at start-up, and the plot is drawn at the end.
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Rectangle

    n = max(1, len(paths))
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig = Figure(figsize=(6 * cols, 6 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, path in zip(axes.flat, paths, strict=False):
        ax.add_patch(
            Rectangle(
                (area_east_m[0], area_north_m[0]),
                area_east_m[1] - area_east_m[0],
                area_north_m[1] - area_north_m[0],
                fill=False,
                linestyle=":",
                color="grey",
            )
        )
        for disc in true_targets:
            ax.add_patch(
                Circle((disc.east_m, disc.north_m), disc.radius_m, color="tab:green", alpha=0.3)
            )
        for disc in true_obstacles:
            ax.add_patch(Circle((disc.east_m, disc.north_m), disc.radius_m, color="black"))
        if true_obstacles:
            # The obstacles are tens of metres across on a map of kilometres: mark them.
            ax.plot(
                [d.east_m for d in true_obstacles],
                [d.north_m for d in true_obstacles],
                "s", color="black", markersize=5, label="obstacle (at t = 0)",
            )  # fmt: skip
        if true_targets:
            ax.plot([], [], "o", color="tab:green", alpha=0.3, markersize=10, label="true target")
        if path.track_ne:
            north, east = zip(*path.track_ne, strict=True)
            ax.plot(east, north, color="tab:blue", linewidth=1.0, label="flight path")
        if path.waypoints_ne:
            wn, we = zip(*path.waypoints_ne, strict=True)
            ax.plot(we, wn, "o", mfc="none", color="tab:orange", markersize=5, label="waypoints")
        if estimates_ne:
            en, ee = zip(*estimates_ne, strict=True)
            ax.plot(ee, en, "x", color="tab:red", markersize=10, mew=2, label="target estimate")
        ax.set_title(f"UAV {path.system_id}")
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        ax.set_aspect("equal")
        ax.legend(loc="upper left", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out_png, dpi=80)


def _plot_overview(
    out_png: Path,
    title: str,
    area_north_m: tuple[float, float],
    area_east_m: tuple[float, float],
    paths: Sequence[VehiclePath],
    estimates_ne: Sequence[tuple[float, float]],
    true_targets: Sequence[Disc],
    true_obstacles: Sequence[Disc],
    searched: NDArray[np.bool_] | None,
) -> None:
    from matplotlib import colormaps
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Rectangle

    fig = Figure(figsize=(10, 10))
    ax = fig.subplots()
    extent = (area_east_m[0], area_east_m[1], area_north_m[0], area_north_m[1])
    if searched is not None:
        ax.imshow(
            np.where(searched, 1.0, np.nan), origin="lower", extent=extent,
            cmap="Greens", vmin=0.0, vmax=2.0, alpha=0.6, interpolation="nearest",
        )  # fmt: skip
        ax.plot([], [], "s", color="tab:green", alpha=0.4, label="searched ground")
    corner, width_m, height_m = (extent[0], extent[2]), extent[1] - extent[0], extent[3] - extent[2]
    ax.add_patch(Rectangle(corner, width_m, height_m, fill=False, linestyle=":", color="grey"))
    colours = colormaps["turbo"](np.linspace(0.0, 1.0, len(paths)))
    for path, colour in zip(paths, colours, strict=True):
        if path.track_ne:
            north, east = zip(*path.track_ne, strict=True)
            ax.plot(east, north, color=colour, linewidth=0.6)
    ax.plot([], [], color="tab:blue", linewidth=0.6, label=f"{len(paths)} flight paths")
    for disc in true_targets:
        ax.add_patch(
            Circle((disc.east_m, disc.north_m), disc.radius_m, fill=False, color="tab:green")
        )
    for disc in true_obstacles:
        ax.plot(disc.east_m, disc.north_m, "s", color="black", markersize=4)
    if estimates_ne:
        en, ee = zip(*estimates_ne, strict=True)
        ax.plot(ee, en, "x", color="tab:red", markersize=10, mew=2, label="target estimate")
    ax.set_title(title)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png, dpi=80)
