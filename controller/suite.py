"""``python -m controller suite``: every scenario of a folder with each planner, and ``OUT/README.md``."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from controller.metrics import RunMetrics
from controller.progress import ProgressBar
from controller.runner import RunOptions, run_scenario_file

__all__ = ["results_table", "run_suite"]


def _fmt(v: float | None, digits: int = 2) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def results_table(runs: list[tuple[RunMetrics, str]]) -> str:
    """Markdown table, one row per robot of each run, with a link to the run's figure."""
    head = ("| scenario | planner | robot | success | time to goal (s) | path / straight line | min clearance (m) "
            "| min robot separation (m) | collisions | cycle p99 (ms) | figure |")
    lines = [head, "|" + "---|" * 11]
    for m, fig in runs:
        for r in m.robots:
            ratio = r.path_length_m / r.straight_line_m if r.straight_line_m > 0 else None
            lines.append(
                f"| {m.scenario} | {m.planner} | {r.name} | {'yes' if m.success else 'no'} | "
                f"{_fmt(r.time_to_goal_s, 1)} | {_fmt(ratio)} | {_fmt(r.min_clearance_m)} | "
                f"{_fmt(r.min_robot_separation_m)} | {r.collisions} | {_fmt(r.cycle_ms_p99)} | "
                f"[{fig.rsplit('.', 1)[-1]}]({fig}) |")
    return "\n".join(lines) + "\n"


def run_suite(folder: Path, out: Path, planners: list[str], opts: RunOptions) -> list[RunMetrics]:
    """Run each ``*.toml`` of ``folder`` (sorted) with each planner; write ``out/README.md``."""
    files = sorted(folder.glob("*.toml"))
    runs: list[tuple[RunMetrics, str]] = []
    bar = ProgressBar(len(files) * len(planners)) if opts.progress else None
    for planner in planners:
        for f in files:
            # every other option as given; the bar replaces each run's own progress line
            o = dataclasses.replace(opts, planner=planner, progress=opts.progress and bar is None)
            from emulator.scenario import load_scenario

            name = load_scenario(f).name
            if bar is not None:
                bar.show(f"{name} [{planner}]")
            m = run_scenario_file(f, out / planner / name, o)
            if bar is not None:
                bar.advance(f"{name} [{planner}] {'ok' if m.success else 'FAILED'}")
            runs.append((m, f"{planner}/{name}/trajectory.{opts.figure_format}"))
    out.mkdir(parents=True, exist_ok=True)
    ok = sum(m.success for m, _ in runs)
    clock = (f"on virtual time, seed {opts.seed} (repeatable)" if opts.virtual_time
             else f"on the wall clock at --speed {opts.speed:g}, seed {opts.seed}")
    text = [f"# Results: {folder}", "", f"{ok} of {len(runs)} runs succeeded (every robot at its goal, zero "
            f"collisions), {clock}. Metrics from the emulator's ground truth; cycle times are the controllers' "
            "wall-clock compute time per 40 ms cycle.", "", results_table(runs), ""]
    for m, fig in runs:
        text += [f"## {m.scenario} — {m.planner}", "", f"![{m.scenario} {m.planner}]({fig})", ""]
    (out / "README.md").write_text("\n".join(text))
    return [m for m, _ in runs]
