"""A seed sweep: every scenario of a set, each with many seeds, through the runner (issue 6's harness).

    python bench/seeds.py [SCENARIO.toml ...] [--seeds 0-19] [-j 2] [--planner dcf2|dvsf2]
                          [--set avoid=true ...] [--real --speed 3] [--runs-out runs.jsonl]

Each run is ``controller.runner.run_scenario``: the embedded emulator, one controller per robot over real
loopback TCP. By default on virtual time (``RunOptions.virtual_time``): the clock moves on as soon as every
task waits, so a run takes what its computation takes and the same seed gives the same run; two planner
variants are then compared on the very same situations, seed by seed. ``--real`` runs on the scaled wall clock
instead (``--speed``), as ``controller run`` does, where the timing of the machine makes every run differ.

``--odom-error-mode MODE`` runs every scenario with that odometry error (``emulator.odometry``: ``none``,
``constant`` (MobileSim's command-line default), ``random_init``, ``random_each_update``) instead of the
file's ``odom_error_mode``. The runner counts a robot as arrived when its controller says so, from its
odometry; each record also keeps ``truth_missed``, the robots that arrived by their odometry but whose true
centre never came within the goal tolerance + 2 cm, and ``final_goal_dist_m``, each robot's true distance
from its goal at the end.

``--set KEY=VALUE`` overrides a ``PlannerConfig`` field (bools true/false, numbers, inf) for a variant;
``--set bounds=1,2,1,1,0.1/6,3,30,20,0.6`` the PSO's bounds (lower/upper of k_r, k_v, k_f, Q, k_dmin).

Per scenario it prints the successes, the runs with a contact (by what was hit: a static obstacle, a mover or
another robot) and the time-outs without a contact; the last line is one JSON object of those figures.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import math
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

# run as ``python bench/seeds.py``: this file's folder must not shadow the ``emulator`` package
if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

ROOT = Path(__file__).resolve().parent.parent
PAPER = sorted((ROOT / "scenarios").glob("paper-*.toml"))


def parse_seeds(text: str) -> list[int]:
    """``0-19``, ``3,5,8`` or a mix (``0-4,9``)."""
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b) + 1) if b else [int(a)])
    return out


def parse_override(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` for a ``PlannerConfig`` field, the value read as that field's default's type."""
    from controller.planner import PlannerConfig

    key, sep, raw = text.partition("=")
    defaults = PlannerConfig()
    if not sep or not hasattr(defaults, key):
        raise argparse.ArgumentTypeError(f"--set wants KEY=VALUE with a PlannerConfig field, got {text!r}")
    current = getattr(defaults, key)
    if key == "bounds":  # LOWER/UPPER, five comma-separated values each (k_r, k_v, k_f, Q, k_dmin)
        from controller.pso import PsoBounds

        lo, _, hi = raw.partition("/")
        try:
            lower, upper = (tuple(float(v) for v in part.split(",")) for part in (lo, hi))
            return key, PsoBounds(lower, upper)  # type: ignore[arg-type]
        except ValueError as e:
            raise argparse.ArgumentTypeError(f"--set bounds=L1,..,L5/U1,..,U5: {e}") from None
    if isinstance(current, tuple):  # fixed_params: five comma-separated values
        return key, tuple(float(v) for v in raw.split(","))
    if isinstance(current, bool):
        if raw.lower() not in ("true", "false"):
            raise argparse.ArgumentTypeError(f"--set {key}: true or false, got {raw!r}")
        return key, raw.lower() == "true"
    if isinstance(current, int):
        return key, int(raw)
    if isinstance(current, float) or current is None:
        return key, float(raw)
    raise argparse.ArgumentTypeError(f"--set {key}: only bool and number fields can be set")


def run_one(path: str, seed: int, overrides: dict[str, Any], real: bool, speed: float,
            planner: str = "dcf2", odom_error_mode: str | None = None) -> dict[str, Any]:
    """One run in a worker process; a plain dict of what the sweep counts."""
    from controller.planner import PlannerConfig
    from controller.runner import RunOptions, run_scenario
    from emulator.odometry import OdomErrorMode
    from emulator.scenario import load_scenario

    scenario = load_scenario(Path(path))
    if odom_error_mode is not None:
        scenario = dataclasses.replace(scenario, odom_error_mode=OdomErrorMode(odom_error_mode))
    config = dataclasses.replace(PlannerConfig(), **overrides) if overrides else None
    opts = RunOptions(planner=planner, speed=speed if real else 1.0, seed=seed, progress=False, planner_config=config,
                      virtual_time=not real)
    t0 = time.perf_counter()
    metrics, rec = asyncio.run(run_scenario(scenario, opts))
    wall = time.perf_counter() - t0
    robots = {r.name for r in scenario.robots}
    movers = {m.name for m in scenario.movers}
    hits = sorted({("robot" if c.other in robots else "mover" if c.other in movers else "static")
                   for c in rec.contacts})
    last = {row.robot: row for row in rec.rows}
    goals = [rc.goal if rc.goal is not None else rc.start[:2] for rc in scenario.robots]
    final = [math.hypot(last[rc.name].x_m - g[0], last[rc.name].y_m - g[1]) for rc, g in zip(scenario.robots, goals,
                                                                                            strict=True)]
    return {
        "scenario": scenario.name, "seed": seed, "odom_error_mode": scenario.odom_error_mode.value,
        "success": metrics.success, "contacts": hits,
        "truth_missed": [r.name for r, t in zip(metrics.robots, rec.goal_time, strict=True) if r.reached and t is None],
        "final_goal_dist_m": [round(d, 4) for d in final],
        "timed_out": [r.name for r in metrics.robots if not r.reached],
        "time_to_goal_s": [r.time_to_goal_s for r in metrics.robots],
        "min_clearance_m": min((r.min_clearance_m for r in metrics.robots if r.min_clearance_m is not None),
                               default=None),
        "wall_s": round(wall, 2),
    }


def summarize(runs: list[dict[str, Any]]) -> dict[str, Any]:
    per: dict[str, dict[str, int]] = {}
    for r in runs:
        s = per.setdefault(r["scenario"], {"runs": 0, "successes": 0, "contact_runs": 0, "timeouts": 0,
                                           "static": 0, "mover": 0, "robot": 0, "truth_missed": 0})
        s["runs"] += 1
        s["truth_missed"] += len(r.get("truth_missed", ()))
        s["successes"] += int(r["success"])
        if r["contacts"]:
            s["contact_runs"] += 1
            for kind in r["contacts"]:
                s[kind] += 1
        elif r["timed_out"]:
            s["timeouts"] += 1
    total = {k: sum(s[k] for s in per.values()) for k in ("runs", "successes", "contact_runs", "timeouts",
                                                         "truth_missed")}
    return {**total, "per_scenario": per}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scenarios", nargs="*", type=Path, default=PAPER)
    p.add_argument("--seeds", type=parse_seeds, default=list(range(20)))
    p.add_argument("-j", "--jobs", type=int, default=2)
    p.add_argument("--planner", choices=("dcf2", "dvsf2"), default="dcf2")
    p.add_argument("--set", dest="overrides", type=parse_override, action="append", default=[])
    p.add_argument("--real", action="store_true", help="the scaled wall clock instead of virtual time")
    p.add_argument("--speed", type=float, default=3.0, help="with --real (default 3)")
    p.add_argument("--odom-error-mode", choices=("none", "constant", "random_init", "random_each_update"),
                   default=None, help="odometry error for every scenario instead of the file's odom_error_mode")
    p.add_argument("--runs-out", type=Path, default=None, help="write every run's record here (JSON lines)")
    args = p.parse_args(argv)
    overrides = dict(args.overrides)
    jobs = [(str(s), seed) for s in args.scenarios for seed in args.seeds]
    t0 = time.perf_counter()
    runs: list[dict[str, Any]] = []
    with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(run_one, path, seed, overrides, args.real, args.speed, args.planner,
                               args.odom_error_mode)
                   for path, seed in jobs]
        for f in futures:
            r = f.result()
            runs.append(r)
            if not r["success"]:
                why = "contact with " + "+".join(r["contacts"]) if r["contacts"] else "timed out"
                print(f"{r['scenario']} seed {r['seed']}: {why}", file=sys.stderr)
    wall = time.perf_counter() - t0
    if args.runs_out is not None:
        args.runs_out.write_text("".join(json.dumps(r) + "\n" for r in runs))
    summary = summarize(runs)
    print(f"{'scenario':<16}{'ok':>4}{'of':>4}{'contact':>9}{'static':>8}{'mover':>7}{'robot':>7}{'timeout':>9}"
          f"{'missed':>8}")
    for name, s in summary["per_scenario"].items():
        print(f"{name:<16}{s['successes']:>4}{s['runs']:>4}{s['contact_runs']:>9}{s['static']:>8}{s['mover']:>7}"
              f"{s['robot']:>7}{s['timeouts']:>9}{s['truth_missed']:>8}")
    print(f"{'all':<16}{summary['successes']:>4}{summary['runs']:>4}{summary['contact_runs']:>9}"
          f"{'':>22}{summary['timeouts']:>9}{summary['truth_missed']:>8}")
    figures = {"planner": args.planner, "mode": "real" if args.real else "virtual",
               "odom_error_mode": args.odom_error_mode or "scenario file",
               "speed": args.speed if args.real else None, "overrides": overrides,
               "seeds": [min(args.seeds), max(args.seeds), len(args.seeds)],
               **summary, "wall_s": round(wall, 1)}
    print(json.dumps(figures, default=str))  # PsoBounds overrides as their repr
    return 0


if __name__ == "__main__":
    sys.exit(main())
