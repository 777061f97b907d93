"""``python -m controller``: ``drive`` one robot, ``run`` a scenario, ``suite`` a folder of scenarios; ``view``,
``animate`` and ``export-rrd`` a recorded run (SPEC)."""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
from pathlib import Path

from controller.drive import add_drive_arguments, run_drive
from controller.planner_args import add_planner_arguments
from controller.viewer import VIEW_COMMANDS, add_view_commands, add_watch_arguments, run_view_command, watch_options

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
    add_planner_arguments(r)
    r.add_argument("--processes", action="store_true", help="run each controller in its own OS process")
    r.add_argument("--virtual-time", action="store_true",
                   help="run on a virtual clock, as fast as the machine computes (repeatable; not with --processes)")
    s = sub.add_parser("suite", help="run every scenario of a folder with each planner")
    s.add_argument("folder", type=Path)
    s.add_argument("--out", type=Path, default=Path("results"))
    s.add_argument("--speed", type=float, default=1.0)
    s.add_argument("--seed", type=int, default=0)
    add_planner_arguments(s, several=True)
    s.add_argument("--processes", action="store_true")
    s.add_argument("--virtual-time", action="store_true", help="every run on a virtual clock (repeatable)")
    for q in (r, s):
        add_watch_arguments(q)
    for q in (d, r, s, *add_view_commands(sub)):
        q.add_argument("-v", "--verbose", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    if args.command == "drive":
        try:
            return asyncio.run(run_drive(args))
        except KeyboardInterrupt:
            return 0
    if args.command in VIEW_COMMANDS:
        return run_view_command(args)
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
                              virtual_time=args.virtual_time, preset=args.preset, overrides=tuple(args.overrides),
                              **watch_options(args))
            return 0 if run_scenario_file(args.scenario, args.out, opts).success else 1
        opts = RunOptions(speed=args.speed, seed=args.seed, processes=args.processes, virtual_time=args.virtual_time,
                          overrides=tuple(args.overrides), **watch_options(args))
        runs = run_suite(args.folder, args.out, args.planner, opts, args.preset)
        return 0 if all(m.success for m in runs) else 1
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0
