"""dcf2's controller: ``drive`` one robot to a goal, ``run`` a scenario against the embedded emulator, ``suite``
a folder of scenarios, ``sweep`` a grid of runs; ``view``, ``animate`` and ``export-rrd`` a recorded run."""

from __future__ import annotations

import argparse
import asyncio
import logging
import os
import sys
from pathlib import Path

from controller.argtypes import DefaultsFormatter, positive_float, seed
from controller.drive import add_drive_arguments, run_drive
from controller.planner_args import add_planner_arguments
from controller.viewer import VIEW_COMMANDS, add_view_commands, add_watch_arguments, run_view_command, watch_options

__all__ = ["main", "program_name"]

EPILOG_DRIVE = "exit status: 0 goal reached, 1 timeout, 2 bad arguments, cannot connect or connection lost; " \
               "SIGINT/SIGTERM stop the robot and exit 0"
EPILOG_RUN = "exit status: 0 every robot reached its goal without contact, 1 otherwise, 2 bad arguments or a bad " \
             "scenario file; SIGINT/SIGTERM stop the robots, write the outputs so far and exit 0"
EPILOG_SUITE = "exit status: 0 every run succeeded, 1 some run failed, 2 bad arguments, a bad scenario file or no " \
               "scenario file in FOLDER; SIGINT/SIGTERM end the current run, write it and the index, exit 0"


def program_name(argv0: str, module: str) -> str:
    """The name the command was started by: ``python -m MODULE`` or the console script's name."""
    base = os.path.basename(argv0)
    return f"python -m {module}" if base in ("__main__.py", "-m", "") else base


def _add_run_options(q: argparse.ArgumentParser) -> None:
    q.add_argument("--speed", type=positive_float, default=1.0,
                   help="simulated seconds per wall second (wall clock; ignored with --virtual-time)")
    q.add_argument("--seed", type=seed, default=0,
                   help="seed of the emulator's generator; robot i's PSO gets seed + i")
    q.add_argument("--perturb", action="store_true",
                   help="the seed also perturbs the world: start poses, sonar noise, odometry error "
                        "(emulator.perturb)")
    q.add_argument("--processes", action="store_true", help="run each controller in its own OS process")
    q.add_argument("--virtual-time", action="store_true",
                   help="run on a virtual clock, as fast as the machine computes (the same seed gives the same run "
                        "on one machine; not with --processes)")


def build_parser(prog: str = "python -m controller") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("drive", help="drive one robot (emulator, MobileSim or a Pioneer) to a goal",
                       description="Connect to one robot and drive it to a goal.", epilog=EPILOG_DRIVE,
                       formatter_class=DefaultsFormatter)
    add_drive_arguments(d)
    r = sub.add_parser("run", help="run one scenario against the embedded emulator", epilog=EPILOG_RUN,
                       description="Run one scenario: the embedded emulator on free loopback ports and one "
                                   "controller per robot; writes metrics.json, trajectories.csv, trajectory.png.",
                       formatter_class=DefaultsFormatter)
    r.add_argument("scenario", type=Path, help="scenario file (TOML; docs/scenarios.md)")
    r.add_argument("--out", type=Path, default=None, help="output folder (default: results/<scenario name>/)")
    add_planner_arguments(r)
    _add_run_options(r)
    s = sub.add_parser("suite", help="run every scenario of a folder with each planner", epilog=EPILOG_SUITE,
                       description="Run every *.toml of FOLDER with each planner (and preset); the run of "
                                   "variant V and scenario S writes under OUT/V/S/ (V: the planner's name; with "
                                   "--preset the preset's, or planner+preset when there are several planners), "
                                   "and OUT/README.md indexes every run.",
                       formatter_class=DefaultsFormatter)
    s.add_argument("folder", type=Path, help="folder of scenario files (*.toml, not recursive)")
    s.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    add_planner_arguments(s, several=True)
    _add_run_options(s)
    for q in (r, s):
        add_watch_arguments(q)
    for q in (d, r, s, *add_view_commands(sub)):
        q.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    _add_sweep(sub)
    return p


def _add_sweep(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from controller.sweep import add_sweep_arguments

    w = sub.add_parser("sweep", help="a grid of scenarios × planners × presets × overrides × seeds on virtual time")
    add_sweep_arguments(w)
    w.add_argument("-v", "--verbose", action="store_true")


def main(argv: list[str] | None = None) -> int:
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
        from controller.sweep import main_sweep

        try:
            return main_sweep(args)
        except KeyboardInterrupt:
            return 0
    if args.virtual_time and args.processes:
        print(f"{parser.prog} {args.command}: error: --virtual-time runs every controller in this process: it "
              "cannot go with --processes", file=sys.stderr)
        return 2
    return _run_or_suite(args)


def _run_or_suite(args: argparse.Namespace) -> int:
    from controller.runner import PERTURBED, RunInterrupted, RunOptions, ScenarioError, run_scenario_file
    from controller.suite import SuiteError, run_suite

    try:
        if args.command == "run":
            opts = RunOptions(planner=args.planner, speed=args.speed, seed=args.seed, processes=args.processes,
                              virtual_time=args.virtual_time, preset=args.preset, overrides=tuple(args.overrides),
                              perturbation=PERTURBED if args.perturb else None, **watch_options(args))
            return 0 if run_scenario_file(args.scenario, args.out, opts).success else 1
        opts = RunOptions(speed=args.speed, seed=args.seed, processes=args.processes, virtual_time=args.virtual_time,
                          overrides=tuple(args.overrides), perturbation=PERTURBED if args.perturb else None,
                          **watch_options(args))
        runs = run_suite(args.folder, args.out, args.planner, opts, args.preset)
        return 0 if all(m.success for m in runs) else 1
    except (ScenarioError, SuiteError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except RunInterrupted as e:
        print(f"\ninterrupted at t = {e.metrics.sim_time_s:.1f} s simulated: robots stopped, outputs so far in "
              f"{e.out_dir}", file=sys.stderr)
        return 0
    except (KeyboardInterrupt, asyncio.CancelledError):
        print("\ninterrupted again: stopped at once, this run's outputs not written", file=sys.stderr)
        return 0
