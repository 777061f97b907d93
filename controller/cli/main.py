"""dcf2's controller: ``drive`` one robot to a goal, ``run`` a scenario against the embedded emulator, ``suite``
a folder of scenarios, ``sweep`` a grid of runs; ``view``, ``animate`` and ``export-rrd`` a recorded run."""

from __future__ import annotations

import argparse
import asyncio
import logging
import os
import sys

from controller.cli.argtypes import DefaultsFormatter
from controller.cli.drive import add_drive_arguments, run_drive
from controller.cli.run import add_run_commands, run_or_suite
from controller.cli.view import VIEW_COMMANDS, add_view_commands, run_view_command

__all__ = ["build_parser", "main", "program_name"]

EPILOG_DRIVE = "exit status: 0 goal reached, 1 timeout, 2 bad arguments, cannot connect or connection lost; " \
               "SIGINT/SIGTERM stop the robot and exit 0"


def program_name(argv0: str, module: str) -> str:
    """The name the command was started by: ``python -m MODULE`` or the console script's name."""
    base = os.path.basename(argv0)
    return f"python -m {module}" if base in ("__main__.py", "-m", "") else base


def build_parser(prog: str = "python -m controller") -> argparse.ArgumentParser:
    """Every subcommand's parser, in the order ``--help`` lists them."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("drive", help="drive one robot (emulator, MobileSim or a Pioneer) to a goal",
                       description="Connect to one robot and drive it to a goal.", epilog=EPILOG_DRIVE,
                       formatter_class=DefaultsFormatter)
    add_drive_arguments(d)
    for q in (d, *add_run_commands(sub), *add_view_commands(sub)):
        q.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    _add_sweep(sub)
    return p


def _add_sweep(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from controller.cli.sweep import add_sweep_arguments

    w = sub.add_parser("sweep", help="a grid of scenarios × planners × presets × overrides × seeds on virtual time")
    add_sweep_arguments(w)
    w.add_argument("-v", "--verbose", action="store_true")


def main(argv: list[str] | None = None) -> int:
    """``python -m controller``: parse, then hand the command to its module; returns the exit status."""
    parser = build_parser(program_name(sys.argv[0], "controller"))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    if args.command == "drive":
        try:
            return asyncio.run(run_drive(args))
        except KeyboardInterrupt:
            return 0
    if args.command in VIEW_COMMANDS:
        return run_view_command(args)
    if args.command == "sweep":
        from controller.cli.sweep import main_sweep

        try:
            return main_sweep(args)
        except KeyboardInterrupt:
            return 0
    if args.virtual_time and args.processes:
        print(f"{parser.prog} {args.command}: error: --virtual-time runs every controller in this process: it "
              "cannot go with --processes", file=sys.stderr)
        return 2
    return run_or_suite(args)
