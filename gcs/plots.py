"""``paths.png``: one panel per UAV, as the paper's Fig. 11.

Each panel shows the vehicle's flight path, the waypoints the GCS sent it,
the GCS's target estimates and, when the caller has it (the launcher behind
``gcs run`` does, from ``truth.json``), the true targets and obstacles.
Axes are east (horizontal) and north (vertical), metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import Circle, Rectangle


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
) -> None:
    """Draw one panel per vehicle and save the figure to ``out_png``."""
    n = max(1, len(paths))
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 6 * rows), squeeze=False)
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
    plt.close(fig)
