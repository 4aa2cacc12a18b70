"""A campaign's statistics: ``summary.md`` and ``campaign.png``, against the coverage bound.

The bound is Koopman's, for N searchers of sweep width W at speed v over an
area A: T* = A / (N W v) is the time to sweep the whole area once without
overlap. A lawnmower that loses nothing to turns or overlap finds a target
placed uniformly at random by t with probability min(1, t / T*) (the best
any search can do); Koopman's random search, 1 - exp(-t / T*). Here
W = 2 (scan radius + target radius): the sensor reads a positive fitness as
soon as the scan circle touches the target disc, so a pass detects any
target whose centre lies within scan + target radius of the track. v is the
vehicles' trim speed (42.08 m/s, the paper's 81.8 kt); t counts from the
mission's start, migration included. The same W is used for T* in the
table and for the curves in the plot. With several targets the curves are
those of one target (the first of k is found sooner).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.score import COLLISION_SEPARATION_M, SAFE_SEPARATION_M
from protocol.mission_file import MissionPlan

#: The Puma's trim speed (paper: 81.8 kt), the speed the vehicles search at.
TRIM_SPEED_MPS = 42.08


@dataclass(frozen=True)
class Bound:
    area_m2: float
    vehicles: int
    sweep_width_m: float
    speed_mps: float

    @property
    def t_star_s(self) -> float:
        """A / (N W v): the time to sweep the area once."""
        return self.area_m2 / (self.vehicles * self.sweep_width_m * self.speed_mps)

    def koopman(self, t_s: np.ndarray) -> np.ndarray:
        return 1.0 - np.exp(-np.asarray(t_s) / self.t_star_s)

    def lawnmower(self, t_s: np.ndarray) -> np.ndarray:
        return np.minimum(1.0, np.asarray(t_s) / self.t_star_s)


def bound_of(plan: MissionPlan) -> Bound:
    (n0, n1), (e0, e1) = plan.area.north_m, plan.area.east_m
    return Bound(
        area_m2=(n1 - n0) * (e1 - e0),
        vehicles=plan.swarm.size,
        sweep_width_m=2.0 * (plan.search.scan_radius_m + plan.search.target_radius_m),
        speed_mps=TRIM_SPEED_MPS,
    )


@dataclass(frozen=True)
class StrategyStats:
    """One strategy's runs; the search measures count only runs with a true target."""

    strategy: str
    runs: int
    completed: int
    with_targets: int  # runs with at least one true target
    succeeded: int  # of those, every true target pinpointed
    detection_s: list[float]  # first detection per run with targets, inf when none
    pinpoint_s: list[float]  # all targets pinpointed per run with targets, inf when not
    max_error_m: list[float]  # runs where every target was matched


def _float(text: str) -> float:
    return float(text) if text else math.inf


def stats_of(rows: Sequence[dict[str, str]], strategy: str) -> StrategyStats:
    mine = [r for r in rows if r["strategy"] == strategy]
    # A run without a true target has nothing to detect: it says nothing of the search.
    searched = [r for r in mine if r["targets"] != "0"]
    return StrategyStats(
        strategy=strategy,
        runs=len(mine),
        completed=sum(r["completed"] == "true" for r in mine),
        with_targets=len(searched),
        succeeded=sum(bool(r["all_pinpointed_s"]) for r in searched),
        detection_s=[_float(r["first_detection_s"]) for r in searched],
        pinpoint_s=[_float(r["all_pinpointed_s"]) for r in searched],
        max_error_m=[float(r["max_error_m"]) for r in searched if r["max_error_m"]],
    )


def quantile(values: Sequence[float], q: float) -> float:
    """The empirical (inverted-CDF) q-quantile; a run without a value counts as inf."""
    if not values:
        return math.nan
    return float(np.quantile(np.asarray(values, dtype=float), q, method="inverted_cdf"))


def _fmt(value: float, unit: str = "") -> str:
    if math.isnan(value):
        return "-"
    if math.isinf(value):
        return "never"
    return f"{value:.0f}{unit}" if abs(value) >= 10 else f"{value:.1f}{unit}"


def summary_table(rows: Sequence[dict[str, str]], strategies: Sequence[str], bound: Bound) -> str:
    """The per-strategy table of ``summary.md`` (markdown)."""
    head = (
        "| strategy | runs | complete | all pinpointed | detection median / p90 (s) | "
        "median detection / T* | pinpoint median / p90 (s) | max error median / p90 (m) |\n"
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n"
    )
    lines = []
    for s in strategies:
        st = stats_of(rows, s)
        if not st.runs:
            continue
        if not st.with_targets:
            lines.append(
                f"| {s} | {st.runs} | {100 * st.completed / st.runs:.0f}% " + "| n/a " * 5 + "|"
            )
            continue
        med = quantile(st.detection_s, 0.5)
        lines.append(
            f"| {s} | {st.runs} | {100 * st.completed / st.runs:.0f}% "
            f"| {100 * st.succeeded / st.with_targets:.0f}% "
            f"| {_fmt(med)} / {_fmt(quantile(st.detection_s, 0.9))} "
            f"| {med / bound.t_star_s:.2f} "
            f"| {_fmt(quantile(st.pinpoint_s, 0.5))} / {_fmt(quantile(st.pinpoint_s, 0.9))} "
            f"| {_fmt(quantile(st.max_error_m, 0.5))} / {_fmt(quantile(st.max_error_m, 0.9))} |"
        )
    return head + "\n".join(lines) + "\n"


def separation_table(rows: Sequence[dict[str, str]], strategies: Sequence[str]) -> str:
    """The per-strategy table of the closest two vehicles came (markdown)."""
    head = (
        "| strategy | runs | min separation (m) | median of run minima (m) | "
        f"runs under {COLLISION_SEPARATION_M:.0f} m | runs under {SAFE_SEPARATION_M:.0f} m |\n"
        "| --- | ---: | ---: | ---: | ---: | ---: |\n"
    )
    lines = []
    for s in strategies:
        # Empty for a one-vehicle mission: nothing to separate.
        minima = [
            float(r["min_separation_m"])
            for r in rows
            if r["strategy"] == s and r["min_separation_m"]
        ]
        if not minima:
            continue
        lines.append(
            f"| {s} | {len(minima)} | {min(minima):.1f} | {quantile(minima, 0.5):.1f} "
            f"| {sum(m < COLLISION_SEPARATION_M for m in minima)} "
            f"| {sum(m < SAFE_SEPARATION_M for m in minima)} |"
        )
    return head + "\n".join(lines) + "\n"


def write_summary(
    out_dir: Path, plan: MissionPlan, spec: object, rows: Sequence[dict[str, str]]
) -> None:
    """Write ``summary.md`` and ``campaign.png`` for the rows so far."""
    strategies = tuple(getattr(spec, "strategies", ()))
    bound = bound_of(plan)
    runs = len(rows)
    text = (
        f"# Campaign: {plan.name}\n\n"
        f"{runs} runs ({', '.join(strategies)}), lockstep: the full ground station and fleet "
        "with real MAVLink encoding over the in-memory link, one seed per run (targets drawn "
        "from the seed where the mission says `random_targets`).\n\n"
        + summary_table(rows, strategies, bound)
        + "\n"
        + "Separation: the closest two vehicles came in each run (3-D, from truth.json); "
        f"under {COLLISION_SEPARATION_M:.0f} m is a collision.\n\n"
        + separation_table(rows, strategies)
        + "\n"
        f"Coverage bound T* = A / (N W v) = {bound.area_m2:.0f} m2 / ({bound.vehicles} x "
        f"{bound.sweep_width_m:.0f} m x {bound.speed_mps} m/s) = {bound.t_star_s:.0f} s, with "
        "W = 2 (scan radius + target radius), the same W as the curves in campaign.png.\n\n"
        "Percentiles count a run that never detected (or never pinpointed every target) as "
        "infinitely late ('never'); 'all pinpointed' is the success rate: every true target "
        "matched by an estimate within scan + target radius and pinpointed. Max error: the "
        "largest estimate error of a run, over runs where every target was matched. Times are "
        "simulated seconds from the mission start (migration included). Runs without a true "
        "target count only toward 'complete'; n/a: no run of the strategy had a target.\n"
    )
    (out_dir / "summary.md").write_text(text)
    plot_campaign(out_dir / "campaign.png", plan.name, rows, strategies, bound)


def plot_campaign(
    path: Path,
    title: str,
    rows: Sequence[dict[str, str]],
    strategies: Sequence[str],
    bound: Bound,
) -> None:
    """Cumulative detection probability per strategy, with the two bounds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    finite = [
        _float(r["first_detection_s"])
        for r in rows
        if math.isfinite(_float(r["first_detection_s"]))
    ]
    t_max = max([1.5 * bound.t_star_s, *finite]) * 1.05
    t = np.linspace(0.0, t_max, 400)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for s in strategies:
        st = stats_of(rows, s)
        if not st.with_targets:
            continue
        times = np.sort(np.asarray(st.detection_s))
        frac = np.searchsorted(times, t, side="right") / st.with_targets
        ax.step(t, frac, where="post", label=f"{s} ({st.runs} runs)")
    ax.plot(t, bound.lawnmower(t), "k--", lw=1, label="lawnmower bound min(1, t/T*)")
    ax.plot(t, bound.koopman(t), "k:", lw=1, label="random search 1 - exp(-t/T*)")
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("P(first detection by t)")
    ax.set_ylim(0, 1.02)
    ax.set_xlim(0, t_max)
    ax.set_title(
        f"{title}: N={bound.vehicles}, W={bound.sweep_width_m:.0f} m, v={bound.speed_mps} m/s, "
        f"T*={bound.t_star_s:.0f} s",
        fontsize=9,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
