"""A sweep's summary: success rates with Wilson intervals, paired differences with bootstrap intervals, a figure.

A *variant* is a planner with its preset and override set; a *run* is one cell (all robots of one scenario and
seed). A run succeeds when every robot reached its goal without a contact (SPEC's ``success``).

* Success rates per scenario and variant, and over all scenarios, with 95 % Wilson score intervals
  (``scipy.stats.binomtest(...).proportion_ci(method="wilson")``).
* Paired differences: for two variants, the runs they share (same scenario and seed) give differences of
  0/1 successes; their mean, a 95 % percentile bootstrap interval over the pairs (``scipy.stats.bootstrap``,
  10 000 resamples, seeded: the same table gives the same summary), and the count of pairs each variant won.
* ``summary.png``: the per-scenario rates and intervals, one bar per variant.
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Paired", "Rate", "paired_difference", "runs_of", "wilson", "write_summary"]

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


def wilson(successes: int, runs: int) -> Rate:
    """The success rate with its 95 % Wilson score interval."""
    from scipy.stats import binomtest

    if runs == 0:
        return Rate(0, 0, float("nan"), float("nan"))
    ci = binomtest(successes, runs).proportion_ci(0.95, method="wilson")
    return Rate(successes, runs, float(ci.low), float(ci.high))


def runs_of(table: list[dict[str, str]]) -> dict[tuple[str, str], dict[int, dict[str, object]]]:
    """(scenario, variant) -> seed -> {"success", "contacts" (set of kinds), "timed_out"} from the rows."""
    out: dict[tuple[str, str], dict[int, dict[str, object]]] = defaultdict(dict)
    for r in table:
        variant = " ".join(x for x in (r["planner"], f"preset={r['preset']}" if r["preset"] else "", r["overrides"])
                           if x)
        run = out[(r["scenario"], variant)].setdefault(int(r["seed"]), {"success": r["success"] == "true",
                                                                         "contacts": set(), "timed_out": False})
        contacts = run["contacts"]
        assert isinstance(contacts, set)
        contacts.update(k for k in r["contacts"].split("+") if k)
        run["timed_out"] = bool(run["timed_out"]) or r["reached"] != "true"
    return out


def paired_difference(a: dict[int, bool], b: dict[int, bool]) -> Paired | None:
    """Mean of a's minus b's success over the keys both have, with a seeded bootstrap interval."""
    from scipy.stats import bootstrap

    keys = sorted(set(a) & set(b))
    if not keys:
        return None
    d = np.array([float(a[k]) - float(b[k]) for k in keys])
    a_only, b_only = int((d > 0).sum()), int((d < 0).sum())
    if np.all(d == d[0]):  # no spread: the interval is the value itself
        return Paired(len(keys), float(d[0]), float(d[0]), float(d[0]), a_only, b_only)
    res = bootstrap((d,), np.mean, n_resamples=BOOTSTRAP_RESAMPLES, confidence_level=0.95, method="percentile",
                    rng=np.random.default_rng(BOOTSTRAP_SEED))
    ci = res.confidence_interval
    return Paired(len(keys), float(d.mean()), float(ci.low), float(ci.high), a_only, b_only)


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


def _paired_section(runs: dict[tuple[str, str], dict[int, dict[str, object]]], scenarios: list[str],
                    variants: list[str]) -> list[str]:
    lines = ["## Paired differences", "", "Success of a minus success of b over the runs both have (same scenario "
             "and seed); 95 % percentile bootstrap interval over the pairs.", "",
             "| a | b | scenario | pairs | difference | 95 % bootstrap | a only | b only |",
             "|---|---|---|---|---|---|---|---|"]
    for a, b in itertools.combinations(variants, 2):
        for sc in [*scenarios, "all"]:
            pick = scenarios if sc == "all" else [sc]
            sa = {(s, seed): bool(r["success"]) for s in pick for seed, r in runs.get((s, a), {}).items()}
            sb = {(s, seed): bool(r["success"]) for s in pick for seed, r in runs.get((s, b), {}).items()}
            p = paired_difference(sa, sb)  # type: ignore[arg-type]
            if p is None:
                continue
            name = f"**{sc}**" if sc == "all" else sc
            lines.append(f"| {a} | {b} | {name} | {p.pairs} | {100 * p.mean:+.1f} pp | {100 * p.low:+.1f} – "
                         f"{100 * p.high:+.1f} pp | {p.a_only} | {p.b_only} |")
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
