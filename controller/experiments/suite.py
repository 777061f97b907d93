"""Every scenario of a folder with each planner (and preset), and ``OUT/README.md`` (what ``controller suite``
runs).

Layout: the run of variant ``V`` and scenario ``S`` writes what ``run`` writes under ``OUT/V/S/`` (``run`` alone
writes ``results/S/``: one variant, no variant level); ``V`` is the planner's name, with ``--preset`` the
preset's, or ``planner+preset`` when there are several planners (``variants``). ``OUT/README.md`` indexes every
run of the suite."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from controller.experiments.metrics import RunMetrics
from controller.experiments.progress import ProgressBar
from controller.experiments.runner import RunInterrupted, RunOptions, load_scenario, run_scenario_file
from controller.experiments.scenario_files import scenario_folder
from controller.planner import default_preset

__all__ = ["results_table", "run_suite", "variants"]


def _fmt(v: float | None, digits: int = 2) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def _variant(m: RunMetrics) -> str:
    return m.planner if m.preset == default_preset(m.planner) else f"{m.planner} {m.preset}"


def results_table(runs: list[tuple[RunMetrics, str | None]]) -> str:
    """Markdown table, one row per robot of each run; with a ``figure`` column linking each run's figure
    unless every figure is None."""
    links = any(fig is not None for _, fig in runs)
    cols = ["scenario", "planner", "robot", "success", "time to goal (s)", "path / straight line",
            "min clearance (m)", "min robot separation (m)", "collisions", "cycle p99 (ms)"]
    cols += ["figure"] if links else []
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for m, fig in runs:
        for r in m.robots:
            ratio = r.path_length_m / r.straight_line_m if r.straight_line_m > 0 else None
            cells = [m.scenario, _variant(m), r.name, "yes" if m.success else "no", _fmt(r.time_to_goal_s, 1),
                     _fmt(ratio), _fmt(r.min_clearance_m), _fmt(r.min_robot_separation_m), str(r.collisions),
                     _fmt(r.cycle_ms_p99)]
            cells += [f"[{fig.rsplit('.', 1)[-1]}]({fig})" if fig is not None else ""] if links else []
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def variants(planners: list[str], presets: list[str] | None) -> list[tuple[str, str | None, str]]:
    """``(planner, preset, label)`` of each variant: every planner with every preset named (or its own). The
    label, the variant's folder under OUT, is the planner's name, the preset's with one planner, or both."""
    if not presets:
        return [(p, None, p.replace(":", "-")) for p in planners]
    if len(planners) == 1:
        return [(planners[0], q, q) for q in presets]
    return [(p, q, f"{p.replace(':', '-')}+{q}") for p in planners for q in presets]


def _suite_files(folder: Path) -> tuple[Path, ...]:
    """The ``*.toml`` files of the suite's ``folder``, each loaded once to check it (ScenarioError names the bad
    one); ScenarioFilesError when ``folder`` is not a folder or there is nothing to run."""
    files = scenario_folder(folder)
    for f in files:
        load_scenario(f)
    return files


def run_suite(folder: Path, out: Path, planners: list[str], opts: RunOptions,
              presets: list[str] | None = None) -> list[RunMetrics]:
    """Run each ``*.toml`` of ``folder`` (sorted) with each planner (and preset); write ``out/README.md``.
    Raises ScenarioFilesError or ScenarioError before anything runs; RunInterrupted after writing the index of the
    runs so far."""
    files = _suite_files(folder)
    todo = variants(planners, presets)
    runs: list[tuple[RunMetrics, str | None]] = []
    bar = ProgressBar(len(files) * len(todo)) if opts.progress else None
    try:
        for planner, preset, label in todo:
            for f in files:
                # every other option as given; the bar replaces each run's own progress line
                o = dataclasses.replace(opts, planner=planner, preset=preset, progress=opts.progress and bar is None)
                name = load_scenario(f).name
                fig = f"{label}/{name}/trajectory.{opts.figure_format}"
                if bar is not None:
                    bar.show(f"{name} [{label}]")
                try:
                    m = run_scenario_file(f, out / label / name, o)
                except RunInterrupted as e:
                    runs.append((e.metrics, fig))
                    raise
                if bar is not None:
                    bar.advance(f"{name} [{label}] {'ok' if m.success else 'FAILED'}")
                runs.append((m, fig))
    finally:
        if runs:
            _write_index(out, folder, runs, opts, complete=len(runs) == len(files) * len(todo))
    return [m for m, _ in runs]


def _write_index(out: Path, folder: Path, runs: list[tuple[RunMetrics, str | None]], opts: RunOptions,
                 complete: bool) -> None:
    out.mkdir(parents=True, exist_ok=True)
    ok = sum(m.success for m, _ in runs)
    clock = (f"on virtual time, seed {opts.seed} (repeatable with the same software)" if opts.virtual_time
             else f"on the wall clock at --speed {opts.speed:g}, seed {opts.seed}")
    partial = "" if complete else " The suite was interrupted: the last run is partial and later runs are missing."
    text = [f"# Results: {folder}", "", f"{ok} of {len(runs)} runs succeeded (every robot at its goal, zero "
            f"collisions), {clock}. Metrics from the emulator's ground truth; cycle times are the controllers' "
            f"wall-clock compute time per 40 ms cycle.{partial}", "", results_table(runs), ""]
    for m, fig in runs:
        text += [f"## {m.scenario} — {m.planner}", "", f"![{m.scenario} {m.planner}]({fig})", ""]
    (out / "README.md").write_text("\n".join(text))
