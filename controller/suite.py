"""``python -m controller suite``: every scenario of a folder with each planner, and ``OUT/README.md``."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from controller.metrics import RunMetrics
from controller.planner import default_preset
from controller.progress import ProgressBar
from controller.runner import RunOptions, run_scenario_file

__all__ = ["results_table", "run_suite"]


def _fmt(v: float | None, digits: int = 2) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def _variant(m: RunMetrics) -> str:
    return m.planner if m.preset == default_preset(m.planner) else f"{m.planner} {m.preset}"


def results_table(runs: list[tuple[RunMetrics, str]]) -> str:
    """Markdown table, one row per robot of each run, with a link to the run's figure."""
    head = ("| scenario | planner | robot | success | time to goal (s) | path / straight line | min clearance (m) "
            "| min robot separation (m) | collisions | cycle p99 (ms) | figure |")
    lines = [head, "|" + "---|" * 11]
    for m, fig in runs:
        for r in m.robots:
            ratio = r.path_length_m / r.straight_line_m if r.straight_line_m > 0 else None
            lines.append(
                f"| {m.scenario} | {_variant(m)} | {r.name} | {'yes' if m.success else 'no'} | "
                f"{_fmt(r.time_to_goal_s, 1)} | {_fmt(ratio)} | {_fmt(r.min_clearance_m)} | "
                f"{_fmt(r.min_robot_separation_m)} | {r.collisions} | {_fmt(r.cycle_ms_p99)} | "
                f"[{fig.rsplit('.', 1)[-1]}]({fig}) |")
    return "\n".join(lines) + "\n"


def variants(planners: list[str], presets: list[str] | None) -> list[tuple[str, str | None, str]]:
    """``(planner, preset, label)`` of each variant: every planner with every preset named (or its own). The
    label, the variant's folder under OUT, is the planner's name, the preset's with one planner, or both."""
    if not presets:
        return [(p, None, p.replace(":", "-")) for p in planners]
    if len(planners) == 1:
        return [(planners[0], q, q) for q in presets]
    return [(p, q, f"{p.replace(':', '-')}+{q}") for p in planners for q in presets]


def run_suite(folder: Path, out: Path, planners: list[str], opts: RunOptions,
              presets: list[str] | None = None) -> list[RunMetrics]:
    """Run each ``*.toml`` of ``folder`` (sorted) with each planner (and preset); write ``out/README.md``."""
    from emulator.scenario import load_scenario

    files = sorted(folder.glob("*.toml"))
    runs: list[tuple[RunMetrics, str]] = []
    runs_of = variants(planners, presets)
    bar = ProgressBar(len(files) * len(runs_of)) if opts.progress else None
    for planner, preset, label in runs_of:
        for f in files:
            # every other option as given; the bar replaces each run's own progress line
            o = dataclasses.replace(opts, planner=planner, preset=preset, progress=opts.progress and bar is None)
            name = load_scenario(f).name
            if bar is not None:
                bar.show(f"{name} [{label}]")
            m = run_scenario_file(f, out / label / name, o)
            if bar is not None:
                bar.advance(f"{name} [{label}] {'ok' if m.success else 'FAILED'}")
            runs.append((m, f"{label}/{name}/trajectory.{opts.figure_format}"))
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
