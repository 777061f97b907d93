"""The crowds and the harder scenes: dcf2 and mppi on the sonar, and ORCA with perfect state, paired by seed.

``python bench/compare.py --crowds [--seeds 80-99]`` runs ``crowd_grids`` (the ``SCENES`` of ``scenarios/extra/``:
the antipodal circle swaps of 8, 16 and 32 robots, the 4-robot doorway, the corridor with a mover and the floors
with two, four and six movers crossing) into ``results/compare-crowds/runs.csv``, with ORCA where the ``bench``
extra's pyrvo is installed, and writes ``docs/comparison-crowds.md`` with ``write_crowd_doc``: per scene and
planner the clean runs and those with every robot at its goal; the successes, contacts and medians of time,
path, turning, jerk, time stopped and clearance; and dcf2 against each other planner, paired by seed. A run of
the 32-robot swap costs about three minutes of one core.
"""

from __future__ import annotations

from pathlib import Path

from bench.compare import ORCA_LABEL, ROOT, Runs, clearances, label, paired_table, planner_table
from controller.experiments.sweep import Grid
from controller.experiments.sweep_stats import robots_of, runs_of, variant_of

SCENES = tuple(ROOT / "scenarios" / "extra" / f"{n}.toml" for n in (
    "eight-robot-circle", "circle-swap-16", "circle-swap-32", "doorway-4", "corridor-mover", "movers-2",
    "movers-4", "movers-6"))
#: (planner, preset) compared, every robot on its sonar alone
PLANNERS = (("dcf2", "dcf2"), ("mppi", "mppi"))
SONAR = ("robot.sensors=sonar",)


def crowd_grids(scenes: tuple[Path, ...], seeds: tuple[int, ...]) -> list[Grid]:
    """One grid per scene and planner: the planner's preset on the sonar, perturbed worlds, the scene's seeds."""
    return [Grid((path,), planners=(planner,), presets=(preset,), overrides=(SONAR,), worlds=("perturbed",),
                 seeds=seeds) for path in scenes for planner, preset in PLANNERS]


def _order(variant: str) -> int:
    names = [f"{preset}, sonar" for _, preset in PLANNERS] + [ORCA_LABEL]
    return names.index(label(variant)) if label(variant) in names else len(names)


def outcome_table(runs: Runs, scenes: list[str], variants: list[str]) -> list[str]:
    """Per scene and planner: the runs, the clean ones, those with every robot at its goal, and those with a
    contact between robots."""
    lines = ["| scene | planner | runs | clean | every robot at its goal | runs with a robot-robot contact |",
             "|---|---|---|---|---|---|"]
    for sc in scenes:
        for v in variants:
            recs = list(runs.get((sc, v), {}).values())
            if recs:
                ok = sum(bool(r["success"]) for r in recs)
                home = sum(not r["timed_out"] for r in recs)
                robot = sum("robot" in r["contacts"] for r in recs)  # type: ignore[operator]
                lines.append(f"| {sc} | {label(v)} | {len(recs)} | {ok} | {home} | {robot} |")
    return lines


def write_crowd_doc(doc: Path, table: list[dict[str, str]], seeds: str, command: str) -> dict[str, list[int]]:
    """The crowd comparison's tables; returns planner -> [clean runs, runs]."""
    runs, robots = runs_of(table), robots_of(table)
    order = [p.stem for p in SCENES]
    scenes = sorted({r["scenario"] for r in table}, key=lambda s: order.index(s) if s in order else len(order))
    variants = sorted({variant_of(r) for r in table}, key=_order)
    totals = {label(v): [sum(bool(r["success"]) for sc in scenes for r in runs.get((sc, v), {}).values()),
                         sum(len(runs.get((sc, v), {})) for sc in scenes)] for v in variants}
    ours = next((v for v in variants if label(v) == "dcf2, sonar"), None)
    text = ["# Crowds and harder scenes", "",
            f"dcf2 and mppi reading their sonar alone, and {ORCA_LABEL}, on scenes of `scenarios/extra/` "
            f"(scenarios/extra/README.md describes each); seeds {seeds}, each world perturbed by its seed, on "
            "virtual time; produced by", "",
            f"```sh\n{command}\n```", "",
            "A run is clean when every robot reached its goal with no contact. Medians are over the robots that "
            "reached their goals; jerk and time stopped are counted until each robot's goal "
            "(`controller/experiments/smoothness.py`).", "",
            "## Outcomes", "", *outcome_table(runs, scenes, variants), "",
            "## Per scene", "", *planner_table(runs, robots, clearances(table), scenes, variants), ""]
    if ours is not None:
        text += ["## dcf2 against each other planner, paired by seed", "",
                 "Success: the mean of the paired differences of 0/1 clean runs with a 95 % percentile bootstrap "
                 "interval. Time to goal: per robot that reached its goal in both runs, dcf2's time minus the "
                 "other's, with a 95 % bootstrap interval, the pairs each was faster in and a two-sided sign "
                 "test.", "", *paired_table(runs, robots, scenes, ours, [v for v in variants if v != ours]), ""]
    doc.write_text("\n".join(text))
    return totals
