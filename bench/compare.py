"""The comparison of planners: DC-F² against its baselines on the paper scenarios, paired by seed.

    python bench/compare.py [--seeds 80-119] [--jobs 2] [--out results/compare] [--doc docs/comparison.md]
    python bench/compare.py --sensors sonar laser [--seeds 80-99]   # -> docs/comparison-sensors.md
    python bench/compare.py --crowds [--seeds 80-99]                # -> docs/comparison-crowds.md
    python bench/compare.py --faults [--seeds 80-87]                # -> docs/comparison-faults.md

Every planner runs every paper scenario with every seed on virtual time, in a world the seed perturbs
(``emulator.perturb``: start pose, sonar noise, odometry error), so that planners with no random choice of
their own get one sample per seed and every planner meets the same starts: the runs of two planners pair by
(scenario, seed), their robots by name. The planners are the presets ``dcf2`` (the project's DC-F²),
``dvsf2`` (the same pipeline, its five parameters fixed at their defaults), ``dvsf2-tuned`` (fixed at the
values ``bench/tune_dvsf2.py`` chose by PSO over training runs), ``paper`` and ``paper-dvsf2`` (eqs. 4-19 as
written, tuned per cycle and fixed), ``mppi`` (``--planner mppi``: sampling model-predictive control on the same
perception and safety cap), and, where the ``bench`` extra's pyrvo is installed, ORCA with perfect
knowledge of every agent's position and velocity (``bench/orca.py``; holonomic, not a sonar planner: a
reference, labelled so). Beside them run three variants of ``dcf2`` whose swarm box bounds k_v from below
(``LOBES``: eq. 13's lobe at most 3, 1.5 and 1 m long instead of 15 m), which show how dcf2 trades caution for
speed.

The runs go through ``controller sweep``'s machinery into ``OUT/runs.csv`` (resumable: cells already there are
skipped), with its ``summary.md``. ``--doc`` gets the tables: per scenario and planner the successes, the runs
with a contact by kind, the medians of time to goal, path over straight line and turning per metre over the
robots that reached their goals, the medians of their RMS jerk and time stopped before the goal
(``controller.experiments.smoothness``), and the median of every robot's smallest clearance; and for dcf2 against each
baseline the paired differences of success (bootstrap interval) and time to goal (bootstrap interval and sign
test), with the figure ``docs/img/comparison.png``; and over every scenario per planner, the lobe variants
included, the success rate, the median time, the paired time against dcf2, the static path and the turning,
with ``docs/img/comparison-tradeoff.png`` (success against time). With ``--sensors`` the sensor is the factor
instead (``bench/compare_sensors.py``): dcf2 and dvsf2 with each sensor on the paper scenarios and on mover scenes
of ``scenarios/extra/``, into ``results/compare-sensors`` and ``docs/comparison-sensors.md``; with ``--crowds``
dcf2, mppi and ORCA on the circle swaps, the doorway, the corridor and the mover floors of ``scenarios/extra/``
(``bench/compare_crowds.py``), into ``results/compare-crowds`` and ``docs/comparison-crowds.md``; with ``--faults``
dcf2, dvsf2 and mppi with every fault off and under each of the link delays, dead front transducers and wheel slip,
each paired with the fault-free runs (``bench/compare_faults.py``), into ``results/compare-faults`` and
``docs/comparison-faults.md``. The last output line
is one JSON object: per planner the successes and runs, and the wall time.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path

# run as ``python bench/compare.py``: this file's folder must not shadow the ``emulator`` package
if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from controller.cli.planner_options import sensors_value
from controller.experiments.sweep import Grid, parse_seeds, read_table, run_sweep
from controller.experiments.sweep_stats import paired_difference, paired_metric, robots_of, runs_of, variant_of, wilson
from controller.planner.config import RobotSettings
from controller.planner.pso import DEFAULT_BOUNDS

ROOT = Path(__file__).resolve().parent.parent
PAPER = tuple(sorted((ROOT / "scenarios").glob("paper-*.toml")))
PRESETS = ("dcf2", "dvsf2", "dvsf2-tuned", "paper", "paper-dvsf2")
MPPI = ("mppi",)  # the presets of ``--planner mppi`` compared (controller/planner/mppi.py)
ORCA_LABEL = "ORCA (perfect state, holonomic)"
#: dcf2 with eq. 13's longest lobe shortened through the swarm's box: k_v's lower bound (``lobe_m``) and the
#: warm start inside it.
LOBES: dict[str, tuple[str, ...]] = {
    "1.5": ("bounds.lower=1,1.5,1,1,0.1",),
    "2": ("bounds.lower=1,2,1,1,0.1", "fixed_params=3,2,10,5,0.3"),
    "2.5": ("bounds.lower=1,2.5,1,1,0.1", "fixed_params=3,2.5,10,5,0.3"),
}
Runs = dict[tuple[str, str], dict[int, dict[str, object]]]
Robots = dict[tuple[str, str], dict[tuple[int, str], dict[str, float]]]


def label(variant: str) -> str:
    """A sweep variant ("dcf2 preset=paper world=perturbed", "orca preset=perfect-state ...") as a name."""
    words = dict(w.split("=", 1) for w in variant.split()[1:] if "=" in w)
    if variant.startswith("orca"):
        return ORCA_LABEL
    name = words.get("preset", variant.split()[0])
    if "bounds.lower" in words:
        return f"{name}, k_v ≥ {words['bounds.lower'].split(',')[1]}"
    if "robot.sensors" in words:
        return f"{name}, {words['robot.sensors']}"
    return name


def lobe_m(k_v: float) -> float:
    """The longest lobe ahead (m) the swarm's box allows with k_v at least ``k_v``: at v_max E_r = 1 / k_v (eq. 14)
    and D_max = k_r E_r R_r / (1 − E_r) (eq. 13) at the box's largest k_r."""
    e_r = 1.0 / k_v
    return DEFAULT_BOUNDS.upper[0] * e_r * RobotSettings().model().radius / (1.0 - e_r)


def _lobes_text() -> str:
    """"3 m (k_v ≥ 1.5), 1.5 m (2) and 1 m (2.5)" from ``LOBES``."""
    parts = [f"{lobe_m(float(k)):g} m ({'k_v ≥ ' if i == 0 else ''}{k})" for i, k in enumerate(LOBES)]
    return ", ".join(parts[:-1]) + " and " + parts[-1]


def _median(values: list[float]) -> str:
    return f"{statistics.median(values):.2f}" if values else "–"


def _median_of(rob: list[dict[str, float]], key: str) -> str:
    """The median of a robot metric over the robots that have it (``sweep_stats.OPTIONAL``)."""
    return _median([m[key] for m in rob if key in m])


def clearances(table: list[dict[str, str]]) -> dict[tuple[str, str], list[float]]:
    """(scenario, variant) -> every robot's smallest clearance to an obstacle (m), reached or not."""
    out: dict[tuple[str, str], list[float]] = defaultdict(list)
    for r in table:
        if r["min_clearance_m"]:
            out[(r["scenario"], variant_of(r))].append(float(r["min_clearance_m"]))
    return out


def planner_table(runs: Runs, robots: Robots, clear: dict[tuple[str, str], list[float]], scenarios: list[str],
                  variants: list[str]) -> list[str]:
    lines = ["| scenario | planner | success | contact runs (static / robot / mover) | median time to goal (s) | "
             "median path / straight line | median turning (rad/m) | median jerk (m/s³) | median time stopped (s) | "
             "median min clearance (m) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for sc in scenarios:
        for v in variants:
            recs = list(runs.get((sc, v), {}).values())
            if not recs:
                continue
            ok = sum(bool(r["success"]) for r in recs)
            kinds = [sum(k in r["contacts"] for r in recs) for k in ("static", "robot", "mover")]  # type: ignore
            contact = sum(bool(r["contacts"]) for r in recs)
            rob = list(robots.get((sc, v), {}).values())
            lines.append(f"| {sc} | {label(v)} | {ok}/{len(recs)} | {contact} ({' / '.join(map(str, kinds))}) | "
                         f"{_median([m['time_to_goal_s'] for m in rob])} | "
                         f"{_median([m['path_ratio'] for m in rob])} | "
                         f"{_median_of(rob, 'turning_rad_per_m')} | {_median_of(rob, 'jerk_rms_mps3')} | "
                         f"{_median_of(rob, 'stopped_s')} | {_median(clear.get((sc, v), []))} |")
    return lines


def paired_table(runs: Runs, robots: Robots, scenarios: list[str], ours: str, others: list[str]) -> list[str]:
    lines = ["| baseline | scenario | success: dcf2 − baseline (95 %) | time pairs | time to goal: dcf2 − baseline, "
             "s (95 %) | dcf2 faster / slower | sign test p |", "|---|---|---|---|---|---|---|"]
    for b in others:
        for sc in scenarios:
            s = paired_difference({k: bool(r["success"]) for k, r in runs.get((sc, ours), {}).items()},
                                  {k: bool(r["success"]) for k, r in runs.get((sc, b), {}).items()})
            t = paired_metric({k: m["time_to_goal_s"] for k, m in robots.get((sc, ours), {}).items()},
                              {k: m["time_to_goal_s"] for k, m in robots.get((sc, b), {}).items()})
            if s is None:
                continue
            succ = f"{100 * s.mean:+.1f} pp ({100 * s.low:+.1f} – {100 * s.high:+.1f})"
            time_cell = "– | – | – | –" if t is None else (
                f"{t.pairs} | {t.mean:+.2f} ({t.low:+.2f} – {t.high:+.2f}) | {t.a_lower} / {t.b_lower} | "
                f"{t.sign_p:.2g}")
            lines.append(f"| {label(b)} | {sc} | {succ} | {time_cell} |")
    return lines


def plot(path: Path, runs: Runs, robots: Robots, scenarios: list[str], variants: list[str]) -> None:
    """Two panels per scenario: success rate (Wilson interval) and median time to goal, a bar per planner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (ax_s, ax_t) = plt.subplots(1, 2, figsize=(12, 6.2), sharey=True)
    height = 0.8 / len(variants)
    y0 = np.arange(len(scenarios))
    for j, v in enumerate(variants):
        rates = [wilson(sum(bool(r["success"]) for r in runs.get((s, v), {}).values()), len(runs.get((s, v), {})))
                 for s in scenarios]
        x = np.array([r.rate for r in rates])
        err = np.array([[r.rate - r.low for r in rates], [r.high - r.rate for r in rates]])
        ax_s.barh(y0 + j * height, x, height=height, xerr=err, capsize=2, label=label(v))
        med = [statistics.median([m["time_to_goal_s"] for m in robots.get((s, v), {}).values()] or [np.nan])
               for s in scenarios]
        ax_t.barh(y0 + j * height, med, height=height)
    ax_s.set_yticks(y0 + 0.4 - height / 2, [s.removeprefix("paper-") for s in scenarios])
    ax_s.invert_yaxis()
    ax_s.set_xlim(0, 1)
    ax_s.set_xlabel("success rate (95 % Wilson interval)")
    ax_t.set_xlabel("median time to goal of the robots that reached it (s)")
    handles, labels = ax_s.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(variants), fontsize="small", frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(path, dpi=150)
    plt.close(fig)


def _pooled(runs: Runs, robots: Robots, v: str, scenarios: list[str]) -> tuple[int, int, list[dict[str, float]]]:
    """Successes, runs and the robots that reached their goals, over ``scenarios``."""
    recs = [r for sc in scenarios for r in runs.get((sc, v), {}).values()]
    return sum(bool(r["success"]) for r in recs), len(recs), [m for sc in scenarios for m in
                                                            robots.get((sc, v), {}).values()]


def tradeoff_table(runs: Runs, robots: Robots, scenarios: list[str], ours: str, variants: list[str]) -> list[str]:
    """Per planner over every scenario: success, median time, the paired time against dcf2, static path, turning."""
    lines = ["| planner | success (95 %) | median time to goal (s) | time to goal − dcf2's, s (95 %) | "
             "median path / straight line, fig4a and fig4b | median turning (rad/m) | median jerk (m/s³) | "
             "median time stopped (s) |", "|---|---|---|---|---|---|---|---|"]
    static = [sc for sc in scenarios if sc.startswith("paper-fig4")]
    for v in variants:
        ok, n, rob = _pooled(runs, robots, v, scenarios)
        rate = wilson(ok, n)
        cell = "–"
        if v != ours:
            t = paired_metric(*({(sc, *k): m["time_to_goal_s"] for sc in scenarios
                                 for k, m in robots.get((sc, x), {}).items()} for x in (v, ours)))
            cell = "–" if t is None else f"{t.mean:+.2f} ({t.low:+.2f} – {t.high:+.2f})"
        path = [m["path_ratio"] for m in _pooled(runs, robots, v, static)[2]]
        lines.append(f"| {label(v)} | {ok}/{n}: {100 * rate.rate:.1f} % ({100 * rate.low:.1f} – "
                     f"{100 * rate.high:.1f}) | {_median([m['time_to_goal_s'] for m in rob])} | {cell} | "
                     f"{_median(path)} | {_median_of(rob, 'turning_rad_per_m')} | "
                     f"{_median_of(rob, 'jerk_rms_mps3')} | {_median_of(rob, 'stopped_s')} |")
    return lines


def plot_tradeoff(path: Path, runs: Runs, robots: Robots, scenarios: list[str], variants: list[str]) -> None:
    """Success rate (Wilson interval) against the median time to goal, a point per planner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    others = iter(("tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:gray"))
    for v in variants:
        ok, n, rob = _pooled(runs, robots, v, scenarios)
        r = wilson(ok, n)
        t = statistics.median([m["time_to_goal_s"] for m in rob]) if rob else float("nan")
        lobe = "k_v" in label(v)
        ax.errorbar([t], [r.rate], yerr=[[r.rate - r.low], [r.high - r.rate]], fmt="s" if lobe else "o",
                    capsize=3, color="tab:blue" if label(v).startswith("dcf2") else next(others))
        ax.annotate(label(v), (t, r.rate), textcoords="offset points", xytext=(6, -12 if lobe else 4),
                    fontsize="small")
    ax.set_xlabel("median time to goal of the robots that reached it, all scenarios (s)")
    ax.set_ylabel("runs at the goal without contact (95 % Wilson interval)")
    ax.grid(alpha=0.4)
    ax.margins(x=0.15)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def write_doc(doc: Path, table: list[dict[str, str]], seeds: str, command: str) -> dict[str, list[int]]:
    """The comparison's tables and figure; returns planner -> [successes, runs]."""
    runs, robots = runs_of(table), robots_of(table)
    scenarios = sorted({s for s, _ in runs})
    order = ("dcf2", *(f"dcf2, k_v ≥ {k}" for k in LOBES), *PRESETS[1:], *MPPI, ORCA_LABEL)
    every = sorted({v for _, v in runs}, key=lambda v: order.index(label(v)) if label(v) in order else 99)
    variants = [v for v in every if "k_v" not in label(v)]  # the presets and ORCA; ``every`` adds the lobes
    ours = next(v for v in variants if label(v) == "dcf2")
    figure = doc.parent / "img" / "comparison.png"
    tradeoff = doc.parent / "img" / "comparison-tradeoff.png"
    figure.parent.mkdir(parents=True, exist_ok=True)
    plot(figure, runs, robots, scenarios, variants)
    plot_tradeoff(tradeoff, runs, robots, scenarios, every)
    totals: dict[str, list[int]] = {label(v): [0, 0] for v in every}
    for (_, v), recs in runs.items():
        totals[label(v)][0] += sum(bool(r["success"]) for r in recs.values())
        totals[label(v)][1] += len(recs)
    text = ["# DC-F² against its baselines", "",
            f"The eight paper scenarios, seeds {seeds}, each world perturbed by its seed (start pose ±3 cm and "
            "±3°, sonar noise ±1 cm, odometry error drawn per robot), on virtual time; produced by", "",
            f"```sh\n{command}\n```", "",
            "A run succeeds when every robot reached its goal with no contact. Medians are over the robots that "
            "reached their goals. " + ORCA_LABEL + " knows every agent's position and velocity exactly and "
            "moves holonomically: a reference for what perfect information buys, not a sonar planner.", "",
            f"![success and time to goal per scenario and planner]({figure.relative_to(doc.parent)})", "",
            "## Per scenario", "",
            *planner_table(runs, robots, clearances(table), scenarios, variants), "", "## Totals", "",
            "| planner | success |", "|---|---|",
            *[f"| {p} | {s}/{n} |" for p, (s, n) in totals.items()], "",
            "## dcf2 against each baseline, paired by scenario and seed", "",
            "Success: the mean of the paired differences of 0/1 successes with a 95 % percentile bootstrap "
            "interval. Time to goal: per robot that reached its goal in both runs, dcf2's time minus the "
            "baseline's, mean with a 95 % bootstrap interval, the pairs in which each was faster and a two-sided "
            "sign test.", "", *paired_table(runs, robots, scenarios, ours, [v for v in variants if v != ours]), "",
            "## Caution against speed", "",
            "dcf2's swarm keeps k_v at the lower edge of its box, where eq. 13's lobe is longest (up to "
            f"{lobe_m(DEFAULT_BOUNDS.lower[1]):g} m ahead at v_max with k_r = {DEFAULT_BOUNDS.upper[0]:g}), so the "
            "robot gives way to everything early and widely. Raising k_v's "
            "lower bound (`--set bounds.lower=1,K,1,1,0.1`, with the warm start `fixed_params` inside the box) "
            f"caps the lobe at {_lobes_text()}. Over every scenario, paired times per "
            "robot that reached its goal in both runs:", "",
            *tradeoff_table(runs, robots, scenarios, ours, every), "",
            f"![success against time to goal per planner]({tradeoff.relative_to(doc.parent)})", ""]
    doc.write_text("\n".join(text))
    return dict(totals)


def run_orca(cells: Iterable[tuple[Path, Sequence[int]]], out: Path) -> bool:
    """ORCA with perfect state (``bench/orca.py``) on each (scenario, seeds) in perturbed worlds, into ``out``, where
    the ``bench`` extra's pyrvo is installed; False (and why on stderr) where it is not."""
    try:
        import pyrvo  # noqa: F401  (the bench extra's)
    except ImportError as e:
        print(f"ORCA left out: {e}", file=sys.stderr)
        return False
    from bench.orca import run_bench

    for path, seeds in cells:
        run_bench((path,), seeds, "perturbed", out)
    return True


def compare_planners(seeds: str, out: Path, doc: Path, jobs: int) -> tuple[dict[str, list[int]], int]:
    """The presets, the lobe variants and (with pyrvo) ORCA on the paper scenarios; the tables into ``doc``."""
    grid = Grid(PAPER, presets=PRESETS, worlds=("perturbed",), seeds=tuple(parse_seeds(seeds)))
    table, ran = run_sweep(grid, out, jobs=jobs, progress=True)
    mppi = Grid(PAPER, planners=("mppi",), presets=MPPI, worlds=("perturbed",), seeds=grid.seeds)
    table, ran_mppi = run_sweep(mppi, out, jobs=jobs, progress=True)
    ran += ran_mppi
    lobes = Grid(PAPER, presets=("dcf2",), overrides=tuple(LOBES.values()), worlds=("perturbed",),
                 seeds=grid.seeds)
    table, ran_lobes = run_sweep(lobes, out, jobs=jobs, progress=True)
    ran += ran_lobes
    if run_orca(((path, parse_seeds(seeds)) for path in PAPER), out):
        table = read_table(out / "runs.csv")
    return write_doc(doc, table, seeds, f"python bench/compare.py --seeds {seeds}"), ran


def run_grids(grids: Iterable[Grid], out: Path, jobs: int) -> int:
    """Every grid's cells not yet in ``out/runs.csv``, one sweep after another; how many were run now."""
    return sum(run_sweep(grid, out, jobs=jobs, progress=True)[1] for grid in grids)


def rows_of_seeds(out: Path, seeds: tuple[int, ...]) -> list[dict[str, str]]:
    """The rows of ``out/runs.csv`` whose seed is one of ``seeds`` (the folder may hold more)."""
    return [r for r in read_table(out / "runs.csv") if int(r["seed"]) in seeds]


def compare_sensors(sensors: list[str], seeds: str, out: Path, doc: Path, jobs: int
                    ) -> tuple[dict[str, list[int]], int]:
    """dcf2 and dvsf2 with each sensor on the paper scenarios and the mover scenes; the tables into ``doc``."""
    from bench.compare_sensors import SCENES, sensor_grid, write_sensor_doc

    grid = sensor_grid((*PAPER, *SCENES), tuple(sensors), tuple(parse_seeds(seeds)))
    ran = run_grids((grid,), out, jobs)
    table = rows_of_seeds(out, grid.seeds)
    command = f"python bench/compare.py --sensors {' '.join(sensors)} --seeds {seeds}"
    return write_sensor_doc(doc, table, seeds, command), ran


def compare_faults(seeds: str, out: Path, doc: Path, jobs: int) -> tuple[dict[str, list[int]], int]:
    """dcf2, dvsf2 and mppi with and without each fault on the paper scenarios; the table into ``doc``."""
    from bench.compare_faults import fault_grids, write_fault_doc

    asked = tuple(parse_seeds(seeds))
    ran = run_grids(fault_grids(asked), out, jobs)
    table = rows_of_seeds(out, asked)
    return write_fault_doc(doc, table, seeds, f"python bench/compare.py --faults --seeds {seeds}"), ran


def compare_crowds(seeds: str, out: Path, doc: Path, jobs: int) -> tuple[dict[str, list[int]], int]:
    """dcf2 and mppi on the sonar and (with pyrvo) ORCA on the crowds and harder scenes; the tables into ``doc``."""
    from bench.compare_crowds import SCENES, crowd_grids, write_crowd_doc

    asked = tuple(parse_seeds(seeds))
    ran = run_grids(crowd_grids(SCENES, asked), out, jobs)
    run_orca(((path, asked) for path in SCENES), out)
    table = rows_of_seeds(out, asked)
    return write_crowd_doc(doc, table, seeds, f"python bench/compare.py --crowds --seeds {seeds}"), ran


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="80-119")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--sensors", nargs="+", type=sensors_value, metavar="sonar|laser|sonar,laser",
                    help="the sensor as the factor: dcf2 and dvsf2 with each (default out and doc: "
                         "results/compare-sensors, docs/comparison-sensors.md)")
    ap.add_argument("--crowds", action="store_true",
                    help="dcf2, mppi and ORCA on the crowds and harder scenes of scenarios/extra (default out and "
                         "doc: results/compare-crowds, docs/comparison-crowds.md)")
    ap.add_argument("--faults", action="store_true",
                    help="dcf2, dvsf2 and mppi under link delays, dead transducers and wheel slip, paired with the "
                         "fault-free runs (default out and doc: results/compare-faults, docs/comparison-faults.md)")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--doc", type=Path)
    args = ap.parse_args()
    start = time.perf_counter()
    if args.crowds:
        totals, ran = compare_crowds(args.seeds, args.out or ROOT / "results" / "compare-crowds",
                                     args.doc or ROOT / "docs" / "comparison-crowds.md", args.jobs)
    elif args.faults:
        totals, ran = compare_faults(args.seeds, args.out or ROOT / "results" / "compare-faults",
                                     args.doc or ROOT / "docs" / "comparison-faults.md", args.jobs)
    elif args.sensors:
        totals, ran = compare_sensors(args.sensors, args.seeds, args.out or ROOT / "results" / "compare-sensors",
                                      args.doc or ROOT / "docs" / "comparison-sensors.md", args.jobs)
    else:
        totals, ran = compare_planners(args.seeds, args.out or ROOT / "results" / "compare",
                                       args.doc or ROOT / "docs" / "comparison.md", args.jobs)
    print(json.dumps({"success": totals, "runs_now": ran, "wall_s": round(time.perf_counter() - start, 1)}))


if __name__ == "__main__":
    main()
