"""``python -m controller``: ``drive`` one robot, ``run`` a scenario, ``suite`` a folder of scenarios, ``sweep`` a
grid of runs (SPEC)."""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
from pathlib import Path

from controller.drive import add_drive_arguments, run_drive

__all__ = ["main"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m controller", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("drive", help="drive one robot (emulator, MobileSim or a Pioneer) to a goal")
    add_drive_arguments(d)
    r = sub.add_parser("run", help="run one scenario against the embedded emulator")
    r.add_argument("scenario", type=Path)
    r.add_argument("--out", type=Path, default=None, help="output folder (default results/<scenario name>/)")
    r.add_argument("--speed", type=float, default=1.0, help="simulated time per wall second")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--planner", choices=("dcf2", "dvsf2"), default="dcf2")
    r.add_argument("--processes", action="store_true", help="run each controller in its own OS process")
    r.add_argument("--virtual-time", action="store_true",
                   help="run on a virtual clock, as fast as the machine computes (repeatable; not with --processes)")
    s = sub.add_parser("suite", help="run every scenario of a folder with each planner")
    s.add_argument("folder", type=Path)
    s.add_argument("--out", type=Path, default=Path("results"))
    s.add_argument("--speed", type=float, default=1.0)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--planner", nargs="+", choices=("dcf2", "dvsf2"), default=["dcf2"])
    s.add_argument("--processes", action="store_true")
    s.add_argument("--virtual-time", action="store_true", help="every run on a virtual clock (repeatable)")
    for q in (d, r, s):
        q.add_argument("-v", "--verbose", action="store_true")
    _add_sweep(sub)
    return p


def _add_sweep(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from controller.sweep import add_sweep_arguments

    w = sub.add_parser("sweep", help="a grid of scenarios × planners × presets × overrides × seeds on virtual time")
    add_sweep_arguments(w)
    w.add_argument("-v", "--verbose", action="store_true")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    if args.command == "drive":
        try:
            return asyncio.run(run_drive(args))
        except KeyboardInterrupt:
            return 0
    if args.command == "sweep":
        from controller.sweep import main_sweep

        try:
            return main_sweep(args)
        except KeyboardInterrupt:
            return 0
    if args.virtual_time and args.processes:
        print("error: --virtual-time runs every controller in this process: it cannot go with --processes",
              file=sys.stderr)
        return 2
    from controller.runner import RunOptions, run_scenario_file
    from controller.suite import run_suite
    from emulator.scenario import ScenarioError

    try:
        if args.command == "run":
            opts = RunOptions(planner=args.planner, speed=args.speed, seed=args.seed, processes=args.processes,
                              virtual_time=args.virtual_time)
            return 0 if run_scenario_file(args.scenario, args.out, opts).success else 1
        opts = RunOptions(speed=args.speed, seed=args.seed, processes=args.processes, virtual_time=args.virtual_time)
        runs = run_suite(args.folder, args.out, args.planner, opts)
        return 0 if all(m.success for m in runs) else 1
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0
