"""The planners under faults of the link and the robot, each fault paired with the same runs without it.

``python bench/compare.py --faults [--seeds 80-87]`` runs dcf2, dvsf2 and mppi on the paper scenarios in
perturbed worlds, once with every fault off and once with each of ``FAULTS`` (a one-way link delay of 50, 100 and
200 ms with a jitter of half of it, transducers 3 and 4 of the front dead, a 5 % wheel slip: a scenario's
``[faults]`` keys, set by the sweep's ``faults.KEY=VALUE`` overrides, docs/emulator.md) into
``results/compare-faults/runs.csv``, and writes ``docs/comparison-faults.md`` with ``write_fault_doc``: per planner
and fault the clean runs, the runs with a contact, the time-outs without one, the median time to goal, and against
the same planner's fault-free runs (paired by scenario and seed) the difference of clean runs with a bootstrap
interval and the time to goal per robot that reached its goal in both, with a bootstrap interval.
"""

from __future__ import annotations

import statistics
from pathlib import Path

from bench.compare import PAPER, Robots, Runs
from controller.experiments.sweep import Grid
from controller.experiments.sweep_stats import paired_difference, paired_metric, robots_of, runs_of, variant_of

#: (label, the sweep's overrides) of every fault compared; the first is none
FAULTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("none", ()),
    ("delay 50 ± 25 ms", ("faults.link_delay_ms=50", "faults.link_jitter_ms=25")),
    ("delay 100 ± 50 ms", ("faults.link_delay_ms=100", "faults.link_jitter_ms=50")),
    ("delay 200 ± 100 ms", ("faults.link_delay_ms=200", "faults.link_jitter_ms=100")),
    ("transducers 3, 4 dead", ("faults.sonar_dead=[3,4]",)),
    ("wheel slip 5 %", ("faults.odometry_slip=0.05",)),
)
#: (label, planner, preset) of every planner compared
PLANNERS = (("dcf2", "dcf2", "dcf2"), ("dvsf2", "dcf2", "dvsf2"), ("mppi", "mppi", "mppi"))


def fault_grids(seeds: tuple[int, ...]) -> list[Grid]:
    """One grid per planner: the paper scenarios × every fault of ``FAULTS`` × seeds, perturbed worlds."""
    overrides = tuple(sets for _label, sets in FAULTS)
    return [Grid(PAPER, planners=(planner,), presets=(preset,), overrides=overrides, worlds=("perturbed",),
                 seeds=seeds) for _label, planner, preset in PLANNERS]


def _variant(planner: str, preset: str, sets: tuple[str, ...]) -> str:
    """The sweep's variant name of a planner and a fault (``sweep_stats.variant_of``)."""
    return variant_of({"planner": planner, "preset": preset, "overrides": " ".join(sets), "world": "perturbed"})


def _pooled(runs: Runs, variant: str) -> dict[tuple[str, int], dict[str, object]]:
    """Every scenario's runs of ``variant``, keyed by (scenario, seed)."""
    return {(sc, seed): r for (sc, v), by_seed in runs.items() if v == variant for seed, r in by_seed.items()}


def _pooled_times(robots: Robots, variant: str) -> dict[tuple[str, int, str], float]:
    """Every robot's time to goal in ``variant``'s runs where it reached its goal, keyed by scenario, seed, robot."""
    return {(sc, seed, name): m["time_to_goal_s"] for (sc, v), by_robot in robots.items() if v == variant
            for (seed, name), m in by_robot.items()}


def fault_rows(runs: Runs, robots: Robots) -> list[str]:
    """The table: a row per planner and fault."""
    lines = ["| planner | fault | clean | runs with a contact | time-outs without one | median time to goal (s) | "
             "clean − without the fault (95 %) | time to goal − without, s (95 %) |",
             "|---|---|---|---|---|---|---|---|"]
    for name, planner, preset in PLANNERS:
        base = _variant(planner, preset, ())
        base_runs, base_times = _pooled(runs, base), _pooled_times(robots, base)
        for label, sets in FAULTS:
            v = _variant(planner, preset, sets)
            recs, times = _pooled(runs, v), _pooled_times(robots, v)
            if not recs:
                continue
            clean = sum(bool(r["success"]) for r in recs.values())
            contact = sum(bool(r["contacts"]) for r in recs.values())
            timeouts = sum(bool(r["timed_out"]) and not r["contacts"] for r in recs.values())
            median = f"{statistics.median(times.values()):.1f}" if times else "–"
            diff, dt = "–", "–"
            if sets:
                s = paired_difference({k: bool(r["success"]) for k, r in recs.items()},
                                      {k: bool(r["success"]) for k, r in base_runs.items()})
                t = paired_metric(times, base_times)
                if s is not None:
                    diff = f"{100 * s.mean:+.1f} pp ({100 * s.low:+.1f} – {100 * s.high:+.1f})"
                if t is not None:
                    dt = f"{t.mean:+.2f} ({t.low:+.2f} – {t.high:+.2f})"
            lines.append(f"| {name} | {label} | {clean}/{len(recs)} | {contact} | {timeouts} | {median} | {diff} | "
                         f"{dt} |")
    return lines


def write_fault_doc(doc: Path, table: list[dict[str, str]], seeds: str, command: str) -> dict[str, list[int]]:
    """``doc`` from the sweep's rows; returns per planner and fault the clean runs and the runs."""
    runs, robots = runs_of(table), robots_of(table)
    lines = ["# The planners under faults", "",
             f"The eight paper scenarios, seeds {seeds}, each world perturbed by its seed, on virtual time, every "
             "planner with its data-age stage and transducer checks (docs/planner.md), each fault against the same "
             "planner's runs without it, paired by scenario and seed; produced by", "", "```sh", command, "```", "",
             "A run is clean when every robot reached its goal with no contact. The difference of clean runs is the "
             "mean of the paired differences with a seeded 95 % bootstrap interval; the time is per robot that "
             "reached its goal in both runs. docs/reliability.md (\"The planner under faults\") says what the rows "
             "show.", "", *fault_rows(runs, robots), ""]
    doc.write_text("\n".join(lines))
    totals: dict[str, list[int]] = {}
    for name, planner, preset in PLANNERS:
        for label, sets in FAULTS:
            recs = _pooled(runs, _variant(planner, preset, sets))
            totals[f"{name}, {label}"] = [sum(bool(r["success"]) for r in recs.values()), len(recs)]
    return totals
