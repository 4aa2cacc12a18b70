"""A campaign's statistics: ``summary.md`` and ``campaign.png``, against the coverage bounds.

Three curves give the first detection of a target placed uniformly at random a yardstick,
for N searchers of sweep width W at speed v over an area A, T* = A / (N W v) being the
time to sweep the whole area once without overlap:

- the perfect sweep, min(1, t / T*): a lawnmower that loses nothing to turns or overlap
  and starts inside the area;
- Koopman's random search, 1 - exp(-t / T*);
- the entry-point bound F(t) (:mod:`gcs.search.bounds`): what any search can have covered
  by t, flying from where the vehicles start at speed v and adding at most N W v of
  ground per second. It is a true bound; its median and 90th percentile are the least a
  search can achieve on the mission.

Here W = 2 (scan radius + target radius): the sensor reads a positive fitness as soon as
the scan circle touches the target disc, so a pass detects any target whose centre lies
within scan + target radius of the track. v is the vehicles' trim speed
(:data:`gcs.search.config.TRIM_SPEED_MPS`); t counts from the mission's start, migration
included. With several targets the curves are those of one target.

Per strategy: median and 90th percentile of first detection with 95 % bootstrap intervals
(:func:`bootstrap_interval`, seeded, so a summary is reproducible), a two-sided
Mann-Whitney U test of the first detections against every other strategy
(:func:`rank_test`), the success rate and the pinpoint error's CEP50 and CEP90 (the
radii holding half and nine tenths of the pinpointed estimates' errors).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import mannwhitneyu

from gcs.score import COLLISION_SEPARATION_M, SAFE_SEPARATION_M
from gcs.search.bounds import CoverageBound, mission_bound
from gcs.search.config import TRIM_SPEED_MPS
from protocol.mission_file import MissionPlan

#: Resamples of a bootstrap interval, and the seed of its generator.
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 12


def bound_of(plan: MissionPlan) -> CoverageBound:
    """The mission's entry-point bound at the vehicles' trim speed."""
    return mission_bound(plan, TRIM_SPEED_MPS)


def perfect_sweep(t_s: ArrayLike, t_star_s: float) -> NDArray[np.float64]:
    """min(1, t / T*): the lossless lawnmower's detection probability by t."""
    return np.asarray(np.minimum(1.0, np.asarray(t_s, dtype=np.float64) / t_star_s))


def koopman(t_s: ArrayLike, t_star_s: float) -> NDArray[np.float64]:
    """1 - exp(-t / T*): Koopman's random search's detection probability by t."""
    return np.asarray(1.0 - np.exp(-np.asarray(t_s, dtype=np.float64) / t_star_s))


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
    pinpoint_error_m: list[float]  # every pinpointed target's error, all runs


def _float(text: str) -> float:
    return float(text) if text else math.inf


def stats_of(rows: Sequence[dict[str, str]], strategy: str) -> StrategyStats:
    mine = [r for r in rows if r["strategy"] == strategy]
    # A run without a true target has nothing to detect: it says nothing of the search.
    searched = [r for r in mine if r["targets"] != "0"]
    errors = [
        float(error)
        for r in searched
        for error, pinned in zip(r["error_m"].split(";"), r["pinpoint_s"].split(";"), strict=True)
        if error and pinned
    ]
    return StrategyStats(
        strategy=strategy,
        runs=len(mine),
        completed=sum(r["completed"] == "true" for r in mine),
        with_targets=len(searched),
        succeeded=sum(bool(r["all_pinpointed_s"]) for r in searched),
        detection_s=[_float(r["first_detection_s"]) for r in searched],
        pinpoint_s=[_float(r["all_pinpointed_s"]) for r in searched],
        pinpoint_error_m=errors,
    )


def quantile(values: Sequence[float], q: float) -> float:
    """The empirical (inverted-CDF) q-quantile; a run without a value counts as inf."""
    if not values:
        return math.nan
    return float(np.quantile(np.asarray(values, dtype=float), q, method="inverted_cdf"))


def bootstrap_interval(
    values: Sequence[float],
    q: float,
    confidence: float = 0.95,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """Percentile-bootstrap interval of the empirical q-quantile (:func:`quantile`).

    The runs are resampled with replacement ``resamples`` times from a generator seeded
    with ``seed``, so the interval is the same for the same values; inf (a run that never
    detected) stays inf, so an interval may end at inf ("never").

    Returns
    -------
    (low, high) : tuple of float
        The ``(1 - confidence) / 2`` and ``(1 + confidence) / 2`` quantiles of the
        resampled q-quantiles; NaN for no values.
    """
    if not values:
        return math.nan, math.nan
    data = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    samples = data[rng.integers(0, len(data), size=(resamples, len(data)))]
    estimates = np.quantile(samples, q, axis=1, method="inverted_cdf")
    tail = 0.5 * (1.0 - confidence)
    low, high = np.quantile(estimates, [tail, 1.0 - tail], method="inverted_cdf")
    return float(low), float(high)


@dataclass(frozen=True)
class RankTest:
    """A two-sided Mann-Whitney U test of two strategies' first detections.

    ``u`` is the statistic of the first sample; ``p_value`` the chance of ranks at least
    this unequal if both came from one distribution; ``earlier`` which strategy's median
    is sooner (None on a tie).
    """

    first: str
    second: str
    u: float
    p_value: float
    earlier: str | None


def rank_test(first: StrategyStats, second: StrategyStats) -> RankTest:
    """Mann-Whitney U of first detection; a run that never detected ranks last (inf)."""
    result = mannwhitneyu(first.detection_s, second.detection_s, alternative="two-sided")
    a, b = quantile(first.detection_s, 0.5), quantile(second.detection_s, 0.5)
    earlier = None if a == b else (first.strategy if a < b else second.strategy)
    return RankTest(first.strategy, second.strategy, float(result.statistic),
                    float(result.pvalue), earlier)  # fmt: skip


def _fmt(value: float, unit: str = "") -> str:
    if math.isnan(value):
        return "-"
    if math.isinf(value):
        return "never"
    return f"{value:.0f}{unit}" if abs(value) >= 10 else f"{value:.1f}{unit}"


def _with_interval(values: Sequence[float], q: float) -> str:
    low, high = bootstrap_interval(values, q)
    return f"{_fmt(quantile(values, q))} [{_fmt(low)}, {_fmt(high)}]"


def _p(p_value: float) -> str:
    return "-" if math.isnan(p_value) else f"{p_value:.2g}"


def _ratio(value: float, reference: float) -> str:
    return (
        "-" if math.isnan(value) else ("never" if math.isinf(value) else f"{value / reference:.2f}")
    )


def summary_table(
    rows: Sequence[dict[str, str]], strategies: Sequence[str], bound: CoverageBound
) -> str:
    """The per-strategy table of ``summary.md`` (markdown)."""
    head = (
        "| strategy | runs | complete | all pinpointed | first detection median [95 % CI] (s) "
        "| p90 [95 % CI] (s) | median / T* | median / bound | p90 / bound "
        "| pinpoint median / p90 (s) | error CEP50 / CEP90 (m) |\n"
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n"
    )
    bound_median_s = bound.time_to_fraction_s(0.5)
    bound_p90_s = bound.time_to_fraction_s(0.9)
    lines = []
    for s in strategies:
        st = stats_of(rows, s)
        if not st.runs:
            continue
        if not st.with_targets:
            lines.append(
                f"| {s} | {st.runs} | {100 * st.completed / st.runs:.0f}% " + "| n/a " * 9 + "|"
            )
            continue
        med = quantile(st.detection_s, 0.5)
        p90 = quantile(st.detection_s, 0.9)
        errors = st.pinpoint_error_m
        lines.append(
            f"| {s} | {st.runs} | {100 * st.completed / st.runs:.0f}% "
            f"| {100 * st.succeeded / st.with_targets:.0f}% "
            f"| {_with_interval(st.detection_s, 0.5)} | {_with_interval(st.detection_s, 0.9)} "
            f"| {_ratio(med, bound.t_star_s)} | {_ratio(med, bound_median_s)} "
            f"| {_ratio(p90, bound_p90_s)} "
            f"| {_fmt(quantile(st.pinpoint_s, 0.5))} / {_fmt(quantile(st.pinpoint_s, 0.9))} "
            f"| {_fmt(quantile(errors, 0.5))} / {_fmt(quantile(errors, 0.9))} |"
        )
    return head + "\n".join(lines) + "\n"


def rank_table(rows: Sequence[dict[str, str]], strategies: Sequence[str]) -> str:
    """Every pair of strategies' rank test of first detection (markdown)."""
    tested = [stats_of(rows, s) for s in strategies]
    tested = [st for st in tested if st.with_targets]
    head = (
        "| strategy | against | U | p-value | earlier median |\n| --- | --- | ---: | ---: | --- |\n"
    )
    lines = []
    for first, second in itertools.combinations(tested, 2):
        test = rank_test(first, second)
        lines.append(
            f"| {test.first} | {test.second} | {test.u:.0f} | {_p(test.p_value)} "
            f"| {test.earlier or 'tie'} |"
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


def bound_lines(bound: CoverageBound) -> str:
    """The paragraph of ``summary.md`` that states T* and the entry-point bound."""
    median_s = bound.time_to_fraction_s(0.5)
    p90_s = bound.time_to_fraction_s(0.9)
    entry_only = replace(bound, starts_ne=bound.starts_ne[:1])
    return (
        f"Koopman's T* = A / (N W v) = {bound.area.area_m2:.0f} m2 / ({bound.vehicles} x "
        f"{bound.sweep_width_m:.0f} m x {bound.speed_mps} m/s) = {bound.t_star_s:.0f} s, with "
        "W = 2 (scan radius + target radius), the same W as the curves in campaign.png.\n\n"
        "Entry-point bound (gcs.search.bounds): no search flying from the vehicles' starts "
        "at v can have covered more than F(t) = min over tau <= t of [|area within "
        "v tau + W/2 of a start| + N W v (t - tau)] / A by t, so a uniformly placed target's "
        f"first detection has median >= {median_s:.0f} s ({median_s / bound.t_star_s:.2f} T*) "
        f"and 90th percentile >= {p90_s:.0f} s ({p90_s / bound.t_star_s:.2f} T*). "
        "'median / bound' and 'p90 / bound' are a strategy's against these (1 is the limit). "
        "Were every vehicle to start at the entry itself: "
        f"{entry_only.time_to_fraction_s(0.5):.0f} s and "
        f"{entry_only.time_to_fraction_s(0.9):.0f} s.\n"
    )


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
        "Rank tests: two-sided Mann-Whitney U of the first detections of each pair of "
        "strategies (a run that never detected ranks last); a p-value under 0.01 says the "
        "two differ beyond the spread of the seeds.\n\n"
        + rank_table(rows, strategies)
        + "\n"
        + "Separation: the closest two vehicles came in each run (3-D, from truth.json); "
        f"under {COLLISION_SEPARATION_M:.0f} m is a collision.\n\n"
        + separation_table(rows, strategies)
        + "\n"
        + bound_lines(bound)
        + "\n"
        "Percentiles count a run that never detected (or never pinpointed every target) as "
        "infinitely late ('never'); the bracket is the 95 % percentile-bootstrap interval "
        f"({BOOTSTRAP_RESAMPLES} resamples of the runs, seeded). 'all pinpointed' is the "
        "success rate: every true target matched by an estimate within scan + target radius "
        "and pinpointed. CEP50 / CEP90: the radii within which half and nine tenths of the "
        "pinpointed targets' estimates lie of the truth. Times are simulated seconds from the "
        "mission start (migration included). Runs without a true target count only toward "
        "'complete'; n/a: no run of the strategy had a target.\n"
    )
    (out_dir / "summary.md").write_text(text)
    plot_campaign(out_dir / "campaign.png", plan.name, rows, strategies, bound)


def plot_campaign(
    path: Path,
    title: str,
    rows: Sequence[dict[str, str]],
    strategies: Sequence[str],
    bound: CoverageBound,
) -> None:
    """Cumulative detection probability per strategy, with the three yardsticks."""
    from matplotlib.figure import Figure

    finite = [
        _float(r["first_detection_s"])
        for r in rows
        if math.isfinite(_float(r["first_detection_s"]))
    ]
    t_max = max([1.5 * bound.t_star_s, *finite]) * 1.05
    t = np.linspace(0.0, t_max, 400)
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for s in strategies:
        st = stats_of(rows, s)
        if not st.with_targets:
            continue
        times = np.sort(np.asarray(st.detection_s))
        frac = np.searchsorted(times, t, side="right") / st.with_targets
        ax.step(t, frac, where="post", label=f"{s} ({st.runs} runs)")
    ax.plot(t, bound.fraction(t), "k-", lw=1.5, label="entry-point bound F(t)")
    ax.plot(t, perfect_sweep(t, bound.t_star_s), "k--", lw=1, label="perfect sweep min(1, t/T*)")
    ax.plot(t, koopman(t, bound.t_star_s), "k:", lw=1, label="random search 1 - exp(-t/T*)")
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
