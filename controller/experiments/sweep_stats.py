"""A sweep's summary: success rates with Wilson intervals, paired differences with bootstrap intervals, a figure.

A *variant* is a planner with its preset and override set; a *run* is one cell (all robots of one scenario and
seed). A run succeeds when every robot reached its goal without a contact (``success`` of ``metrics.json``,
docs/scenarios.md).

* Success rates per scenario and variant, and over all scenarios, with 95 % Wilson score intervals
  (``scipy.stats.binomtest(...).proportion_ci(method="wilson")``).
* Paired differences: for two variants, the runs they share (same scenario and seed) give differences of
  0/1 successes; their mean, a 95 % percentile bootstrap interval over the pairs (``scipy.stats.bootstrap``,
  10 000 resamples, seeded: the same table gives the same summary), and the count of pairs each variant won.
* Paired robot metrics: for two variants, each robot that reached its goal in both runs of a pair gives the
  differences of its time to goal, its path over the straight line, its turning per metre, its RMS jerk and its
  time stopped (controller.experiments.smoothness); their mean with
  the same bootstrap interval, the count of pairs in which each variant's value was lower, and a two-sided
  sign test over those counts (``scipy.stats.binomtest``, p = 0.5).
* ``summary.png``: the per-scenario rates and intervals, one bar per variant.

A variant is named by its planner, preset, overrides and, when the seed perturbs it, its world
(``world=perturbed``).
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["METRICS", "Paired", "PairedMetric", "Rate", "paired_difference", "paired_metric", "robots_of", "runs_of",
           "variant_of", "wilson", "write_summary"]

BOOTSTRAP_SEED = 0
BOOTSTRAP_RESAMPLES = 10_000


@dataclass(frozen=True, slots=True)
class Rate:
    successes: int
    runs: int
    low: float
    high: float

    @property
    def rate(self) -> float:
        return self.successes / self.runs if self.runs else float("nan")


@dataclass(frozen=True, slots=True)
class Paired:
    pairs: int
    mean: float  # success rate of a minus that of b
    low: float
    high: float
    a_only: int  # pairs where a succeeded and b did not
    b_only: int


@dataclass(frozen=True, slots=True)
class PairedMetric:
    pairs: int
    mean: float  # mean of a's value minus b's
    low: float
    high: float
    a_lower: int  # pairs where a's value is lower (shorter, faster, smoother)
    b_lower: int
    sign_p: float  # two-sided sign test over a_lower and b_lower (ties left out)


# the per-robot metrics compared in pairs: (name, what it is)
METRICS = (("time_to_goal_s", "time to goal (s)"), ("path_ratio", "path / straight line"),
           ("turning_rad_per_m", "turning (rad/m)"), ("jerk_rms_mps3", "jerk, RMS (m/s³)"),
           ("stopped_s", "time stopped (s)"))
OPTIONAL = ("turning_rad_per_m", "jerk_rms_mps3", "stopped_s")  # columns a robot may leave empty


def wilson(successes: int, runs: int) -> Rate:
    """The success rate with its 95 % Wilson score interval."""
    from scipy.stats import binomtest

    if runs == 0:
        return Rate(0, 0, float("nan"), float("nan"))
    ci = binomtest(successes, runs).proportion_ci(0.95, method="wilson")
    return Rate(successes, runs, float(ci.low), float(ci.high))


def variant_of(row: dict[str, str]) -> str:
    """A row's variant: planner, preset, overrides, and the world when the seed perturbs it."""
    world = f"world={row['world']}" if row.get("world", "fixed") != "fixed" else ""
    return " ".join(x for x in (row["planner"], f"preset={row['preset']}" if row["preset"] else "",
                                row["overrides"], world) if x)


def runs_of(table: list[dict[str, str]]) -> dict[tuple[str, str], dict[int, dict[str, object]]]:
    """(scenario, variant) -> seed -> {"success", "contacts" (set of kinds), "timed_out"} from the rows."""
    out: dict[tuple[str, str], dict[int, dict[str, object]]] = defaultdict(dict)
    for r in table:
        run = out[(r["scenario"], variant_of(r))].setdefault(int(r["seed"]), {"success": r["success"] == "true",
                                                                         "contacts": set(), "timed_out": False})
        contacts = run["contacts"]
        assert isinstance(contacts, set)
        contacts.update(k for k in r["contacts"].split("+") if k)
        run["timed_out"] = bool(run["timed_out"]) or r["reached"] != "true"
    return out


def robots_of(table: list[dict[str, str]]) -> dict[tuple[str, str], dict[tuple[int, str], dict[str, float]]]:
    """(scenario, variant) -> (seed, robot) -> METRICS' values, for every robot that reached its goal."""
    out: dict[tuple[str, str], dict[tuple[int, str], dict[str, float]]] = defaultdict(dict)
    for r in table:
        if r["reached"] != "true" or not r["time_to_goal_s"]:
            continue
        values = {"time_to_goal_s": float(r["time_to_goal_s"]),
                  "path_ratio": float(r["path_length_m"]) / float(r["straight_line_m"])}
        values.update({k: float(r[k]) for k in OPTIONAL if r.get(k)})
        out[(r["scenario"], variant_of(r))][(int(r["seed"]), r["robot"])] = values
    return out


def _mean_interval(d: NDArray[np.float64]) -> tuple[float, float]:
    """The seeded 95 % percentile bootstrap interval of the mean of ``d`` (the value itself without spread)."""
    from scipy.stats import bootstrap

    if np.all(d == d[0]):
        return float(d[0]), float(d[0])
    res = bootstrap((d,), np.mean, n_resamples=BOOTSTRAP_RESAMPLES, confidence_level=0.95, method="percentile",
                    rng=np.random.default_rng(BOOTSTRAP_SEED))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def paired_difference(a: dict[Any, bool], b: dict[Any, bool]) -> Paired | None:
    """Mean of a's minus b's success over the keys both have, with a seeded bootstrap interval."""
    keys = sorted(set(a) & set(b))
    if not keys:
        return None
    d = np.array([float(a[k]) - float(b[k]) for k in keys])
    low, high = _mean_interval(d)
    return Paired(len(keys), float(d.mean()), low, high, int((d > 0).sum()), int((d < 0).sum()))


def paired_metric(a: dict[Any, float], b: dict[Any, float]) -> PairedMetric | None:
    """a's minus b's value over the keys both have: mean, bootstrap interval, lower counts and a sign test."""
    from scipy.stats import binomtest

    keys = sorted(set(a) & set(b))
    if not keys:
        return None
    d = np.array([a[k] - b[k] for k in keys])
    low, high = _mean_interval(d)
    a_lower, b_lower = int((d < 0).sum()), int((d > 0).sum())
    p = binomtest(a_lower, a_lower + b_lower, 0.5).pvalue if a_lower + b_lower else 1.0
    return PairedMetric(len(keys), float(d.mean()), low, high, a_lower, b_lower, float(p))


def _pct(v: float) -> str:
    return "–" if v != v else f"{100 * v:.1f} %"


def _rates_section(runs: dict[tuple[str, str], dict[int, dict[str, object]]], scenarios: list[str],
                   variants: list[str]) -> list[str]:
    lines = ["## Success rates", "", "| scenario | variant | success | rate | 95 % Wilson | contact runs | "
             "time-outs without contact |", "|---|---|---|---|---|---|---|"]
    for sc in [*scenarios, "all"]:
        for v in variants:
            cells = [runs.get((s, v), {}) for s in (scenarios if sc == "all" else [sc])]
            recs = [r for c in cells for r in c.values()]
            if not recs:
                continue
            rate = wilson(sum(bool(r["success"]) for r in recs), len(recs))
            contact = sum(bool(r["contacts"]) for r in recs)
            timeouts = sum(bool(r["timed_out"]) and not r["contacts"] for r in recs)
            name = f"**{sc}**" if sc == "all" else sc
            lines.append(f"| {name} | {v} | {rate.successes} / {rate.runs} | {_pct(rate.rate)} | "
                         f"{_pct(rate.low)} – {_pct(rate.high)} | {contact} | {timeouts} |")
    return lines


def _pair_cells(variants: list[str], scenarios: list[str]) -> Iterator[tuple[str, str, list[str], str]]:
    """Every two variants × every scenario and "all": (a, b, the scenarios to pool, the row's scenario name)."""
    for a, b in itertools.combinations(variants, 2):
        for sc in [*scenarios, "all"]:
            yield a, b, scenarios if sc == "all" else [sc], f"**{sc}**" if sc == "all" else sc


def _paired_section(runs: dict[tuple[str, str], dict[int, dict[str, object]]], scenarios: list[str],
                    variants: list[str]) -> list[str]:
    lines = ["## Paired differences", "", "Success of a minus success of b over the runs both have (same scenario "
             "and seed); 95 % percentile bootstrap interval over the pairs.", "",
             "| a | b | scenario | pairs | difference | 95 % bootstrap | a only | b only |",
             "|---|---|---|---|---|---|---|---|"]
    for a, b, pick, name in _pair_cells(variants, scenarios):
        sa = {(s, seed): bool(r["success"]) for s in pick for seed, r in runs.get((s, a), {}).items()}
        sb = {(s, seed): bool(r["success"]) for s in pick for seed, r in runs.get((s, b), {}).items()}
        p = paired_difference(sa, sb)
        if p is not None:
            lines.append(f"| {a} | {b} | {name} | {p.pairs} | {100 * p.mean:+.1f} pp | {100 * p.low:+.1f} – "
                         f"{100 * p.high:+.1f} pp | {p.a_only} | {p.b_only} |")
    return lines


def _metrics_section(robots: dict[tuple[str, str], dict[tuple[int, str], dict[str, float]]], scenarios: list[str],
                     variants: list[str]) -> list[str]:
    lines = ["## Paired robot metrics", "", "a's value minus b's for each robot that reached its goal in both runs "
             "(same scenario, seed and robot); 95 % percentile bootstrap interval; the pairs in which each value "
             "was lower; a two-sided sign test.", "",
             "| a | b | scenario | metric | pairs | mean a − b | 95 % bootstrap | a lower | b lower | sign test p |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for a, b, pick, name in _pair_cells(variants, scenarios):
        for key, label in METRICS:
            va = {(s, k): m[key] for s in pick for k, m in robots.get((s, a), {}).items() if key in m}
            vb = {(s, k): m[key] for s in pick for k, m in robots.get((s, b), {}).items() if key in m}
            p = paired_metric(va, vb)
            if p is not None:
                lines.append(f"| {a} | {b} | {name} | {label} | {p.pairs} | {p.mean:+.3g} | {p.low:+.3g} – "
                             f"{p.high:+.3g} | {p.a_lower} | {p.b_lower} | {p.sign_p:.2g} |")
    return lines


def write_summary(out: Path, table: list[dict[str, str]]) -> None:
    """``out/summary.md`` and ``out/summary.png`` from the sweep's rows."""
    runs = runs_of(table)
    scenarios = list(dict.fromkeys(s for s, _ in runs))
    variants = list(dict.fromkeys(v for _, v in runs))
    total = sum(len(c) for c in runs.values())
    text = ["# Sweep summary", "", f"{total} runs ({len(table)} robot rows in `runs.csv`) on virtual time: "
            f"{len(scenarios)} scenarios × {len(variants)} variants. A run succeeds when every robot reached its "
            "goal with zero contacts.", "", "![success rates](summary.png)", ""]
    text += [*_rates_section(runs, scenarios, variants), ""]
    if len(variants) > 1:
        text += [*_paired_section(runs, scenarios, variants), ""]
        text += [*_metrics_section(robots_of(table), scenarios, variants), ""]
    (out / "summary.md").write_text("\n".join(text))
    plot_rates(out / "summary.png", runs, scenarios, variants)


def plot_rates(path: Path, runs: dict[tuple[str, str], dict[int, dict[str, object]]], scenarios: list[str],
               variants: list[str]) -> None:
    """Horizontal bars: each scenario's success rate per variant, with its Wilson interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 0.5 + 0.35 * len(scenarios) * len(variants) + 0.4 * len(scenarios)))
    height = 0.8 / len(variants)
    for j, v in enumerate(variants):
        rates = [wilson(sum(bool(r["success"]) for r in runs.get((s, v), {}).values()), len(runs.get((s, v), {})))
                 for s in scenarios]
        y = np.arange(len(scenarios)) + j * height
        x = np.array([r.rate for r in rates])
        err = np.array([[r.rate - r.low for r in rates], [r.high - r.rate for r in rates]])
        ax.barh(y, x, height=height, xerr=err, capsize=2, label=v)
    ax.set_yticks(np.arange(len(scenarios)) + 0.4 - height / 2, scenarios)
    ax.invert_yaxis()
    ax.set_xlim(0, 1)
    ax.set_xlabel("success rate (95 % Wilson interval)")
    ax.legend(loc="lower left", fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
