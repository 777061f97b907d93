"""``python -m controller.experiments.readme``: write README.md's results section from what ``make demo`` and
``make seeds`` wrote, so the README shows what the commands give and not what someone copied from an older run.

    python -m controller.experiments.readme [--results results] [--seeds results/seeds] [--readme README.md]
                                [--figure paper-fig5] [--check]

It replaces the text between the markers ``<!-- results:begin -->`` and ``<!-- results:end -->`` with

* the demo's table, one row per robot of every run found in ``RESULTS/<planner>/<scenario>/metrics.json``
  (the layout ``controller suite`` writes), and the figure of ``--figure`` with dcf2, copied to
  ``docs/img/<figure>-dcf2.png`` with a caption made from its metrics;
* the rates over seeds from ``--seeds``'s ``runs.csv`` (``controller sweep``), when there is one: per scenario
  and planner, runs, successes, runs with a contact and time-outs;
* the machine it ran on (this machine: run it where the results were made, as ``make readme`` does).

``--check`` writes nothing and exits 1 when the README's section differs from what would be written.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controller.experiments.metrics import RobotMetrics, RunMetrics
from controller.experiments.suite import results_table
from controller.planner import default_preset

__all__ = ["BEGIN", "END", "SeedRates", "load_runs", "load_seed_rates", "main", "render", "replace_section"]

BEGIN = "<!-- results:begin -->"
END = "<!-- results:end -->"
PLANNER_ORDER = ("dcf2", "dvsf2")


def _robot(d: dict[str, Any]) -> RobotMetrics:
    keys = RobotMetrics.__dataclass_fields__
    return RobotMetrics(**{k: d[k] for k in keys if k in d})


def load_runs(results: Path) -> list[RunMetrics]:
    """Every ``results/<planner>/<scenario>/metrics.json``, dcf2 first, then by scenario name."""
    runs = []
    for f in results.glob("*/*/metrics.json"):
        d = json.loads(f.read_text())
        runs.append(RunMetrics(d["scenario"], d["planner"], d["seed"], d["success"], d["sim_time_s"],
                               [_robot(r) for r in d["robots"]], d.get("preset", default_preset(d["planner"]))))

    def order(m: RunMetrics) -> tuple[int, str, str]:
        rank = PLANNER_ORDER.index(m.planner) if m.planner in PLANNER_ORDER else len(PLANNER_ORDER)
        return rank, m.planner, m.scenario

    return sorted(runs, key=order)


@dataclass(frozen=True, slots=True)
class SeedRates:
    """One scenario and planner over a range of seeds (``controller sweep``'s rows)."""

    scenario: str
    planner: str
    seeds: tuple[int, int]
    runs: int
    successes: int
    contact_runs: int
    timeouts: int


def load_seed_rates(folder: Path) -> list[SeedRates]:
    """Rates per (scenario, planner) from ``folder/runs.csv`` (``controller sweep``: one row per robot per run;
    a planner with a preset counts as ``planner preset``)."""
    table = folder / "runs.csv"
    if not table.exists():
        return []
    runs: dict[tuple[str, str, str], list[dict[str, str]]] = {}
    with table.open(newline="") as f:
        for row in csv.DictReader(f):
            label = row["planner"] + (f" {row['preset']}" if row["preset"] else "")
            runs.setdefault((row["scenario"], label, row["seed"]), []).append(row)
    groups: dict[tuple[str, str], list[list[dict[str, str]]]] = {}
    for (scenario, label, _seed), rows in runs.items():
        groups.setdefault((scenario, label), []).append(rows)
    rates = []
    for (name, label), rs in sorted(groups.items()):
        seeds = [int(r[0]["seed"]) for r in rs]
        contact = [any(x["contacts"] for x in r) for r in rs]
        timeouts = sum(not c and not all(x["reached"] == "true" for x in r) for r, c in zip(rs, contact, strict=True))
        rates.append(SeedRates(name, label, (min(seeds), max(seeds)), len(rs),
                               sum(r[0]["success"] == "true" for r in rs), sum(contact), timeouts))
    return sorted(rates, key=lambda s: (PLANNER_ORDER.index(s.planner) if s.planner in PLANNER_ORDER else 9,
                                        s.scenario))


def _pct(k: int, n: int) -> str:
    return f"{k} ({100.0 * k / n:.1f} %)" if n else "0"


def rates_table(rates: list[SeedRates]) -> str:
    lines = ["| scenario | planner | seeds | runs | success | runs with a contact | time-outs |",
             "|---|---|---|---|---|---|---|"]
    for s in rates:
        lines.append(f"| {s.scenario} | {s.planner} | {s.seeds[0]}-{s.seeds[1]} | {s.runs} | "
                     f"{_pct(s.successes, s.runs)} | {s.contact_runs} | {s.timeouts} |")
    for planner in dict.fromkeys(s.planner for s in rates):
        mine = [s for s in rates if s.planner == planner]
        n = sum(s.runs for s in mine)
        lines.append(f"| **all** | {planner} | | {n} | {_pct(sum(s.successes for s in mine), n)} | "
                     f"{sum(s.contact_runs for s in mine)} | {sum(s.timeouts for s in mine)} |")
    return "\n".join(lines) + "\n"


def machine() -> str:
    """This machine in a few words: CPU model, cores, and the numeric libraries' versions."""
    import numba
    import numpy

    model = platform.processor() or platform.machine()
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {numpy.__version__}, " \
           f"numba {numba.__version__}"


def _caption(m: RunMetrics) -> str:
    parts = []
    for r in m.robots:
        ratio = r.path_length_m / r.straight_line_m if r.straight_line_m > 0 else float("nan")
        at = f"at its goal in {r.time_to_goal_s:.1f} s" if r.reached and r.time_to_goal_s is not None \
            else "not at its goal"
        clear = f"{r.min_clearance_m:.2f}" if r.min_clearance_m is not None else "–"
        parts.append(f"{r.name} {at}, path {ratio:.2f}x the straight line, {clear} m from obstacles at the closest")
    seps = [r.min_robot_separation_m for r in m.robots if r.min_robot_separation_m is not None]
    sep = f"; the robots stay {min(seps):.2f} m apart or more" if seps else ""
    hits = sum(r.collisions for r in m.robots)
    return f"{m.scenario}, {m.planner}, seed {m.seed}: " + "; ".join(parts) + sep + \
        f"; {hits} contact{'s' if hits != 1 else ''}."


def render(runs: list[RunMetrics], rates: list[SeedRates], figure: str | None, where: str) -> str:
    """The section's text, markers included."""
    out = [BEGIN, "<!-- written by `python -m controller.experiments.readme` (make readme) from results/: do not "
           "edit -->", ""]
    fig = next((m for m in runs if m.scenario == figure and m.planner == "dcf2"), None)
    if fig is not None:
        out += [f"![{fig.scenario} with dcf2](docs/img/{fig.scenario}-dcf2.png)", "", f"*{_caption(fig)}*", ""]
    ok = sum(m.success for m in runs)
    out += [f"`make demo` (virtual time, seed 0, one run of each scenario with each planner; every row is one "
            f"robot): {ok} of {len(runs)} runs succeeded, on {where}.", "",
            results_table([(m, None) for m in runs]).rstrip("\n"), ""]
    if rates:
        out += ["Over seeds (`make seeds`: `controller sweep`, virtual time, on the same machine), the rates that "
                "one run cannot show:", "", rates_table(rates).rstrip("\n"), ""]
    out.append(END)
    return "\n".join(out)


def replace_section(text: str, section: str) -> str:
    """``text`` with everything from BEGIN to END (inclusive) replaced by ``section``."""
    i, j = text.find(BEGIN), text.find(END)
    if i < 0 or j < i:
        raise ValueError(f"no {BEGIN} ... {END} markers")
    return text[:i] + section + text[j + len(END):]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m controller.experiments.readme", description=__doc__.split("\n\n")[0])
    p.add_argument("--results", type=Path, default=Path("results"), help="what make demo wrote (default results)")
    p.add_argument("--seeds", type=Path, default=Path("results/seeds"),
                   help="controller sweep's output folder with runs.csv (default results/seeds)")
    p.add_argument("--readme", type=Path, default=Path("README.md"))
    p.add_argument("--figure", default="paper-fig5", help="the scenario whose dcf2 figure the README shows")
    p.add_argument("--check", action="store_true", help="exit 1 if the section is not what would be written")
    args = p.parse_args(argv)
    runs = load_runs(args.results)
    if not runs:
        print(f"error: {args.results}: no <planner>/<scenario>/metrics.json (run make demo first)", file=sys.stderr)
        return 2
    section = render(runs, load_seed_rates(args.seeds), args.figure, machine())
    try:
        text = replace_section(args.readme.read_text(), section)
    except (OSError, ValueError) as e:
        print(f"error: {args.readme}: {e}", file=sys.stderr)
        return 2
    if args.check:
        same = text == args.readme.read_text()
        print(f"{args.readme}: results section {'up to date' if same else 'differs from ' + str(args.results)}")
        return 0 if same else 1
    args.readme.write_text(text)
    png = args.results / "dcf2" / args.figure / "trajectory.png"
    if png.exists():
        dest = args.readme.parent / "docs" / "img" / f"{args.figure}-dcf2.png"
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(png, dest)
    print(f"{args.readme}: results section written from {args.results} ({len(runs)} runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
