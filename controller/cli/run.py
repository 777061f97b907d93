"""``python -m controller run`` (one scenario) and ``suite`` (every scenario of a folder with each planner): their
options, and the exit status of what ``controller.experiments`` ran."""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path

from controller.cli.argtypes import DefaultsFormatter, positive_float, seed
from controller.cli.planner_options import add_planner_arguments
from controller.cli.view import add_watch_arguments, watch_options

__all__ = ["add_run_commands", "run_or_suite"]

EPILOG_RUN = "exit status: 0 every robot reached its goal without contact, 1 otherwise, 2 bad arguments or a bad " \
             "scenario file; SIGINT/SIGTERM stop the robots, write the outputs so far and exit 0"
EPILOG_SUITE = "exit status: 0 every run succeeded, 1 some run failed, 2 bad arguments, a bad scenario file or no " \
               "scenario file in FOLDER; SIGINT/SIGTERM end the current run, write it and the index, exit 0"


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


def add_run_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> list[argparse.ArgumentParser]:
    """The ``run`` and ``suite`` subcommands; returns their parsers."""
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
    return [r, s]


def run_or_suite(args: argparse.Namespace) -> int:
    """Run the scenario or the suite the arguments name: 0 all succeeded, 1 some did not, 2 bad input."""
    from controller.experiments.runner import PERTURBED, RunInterrupted, RunOptions, ScenarioError, run_scenario_file
    from controller.experiments.scenario_files import ScenarioFilesError
    from controller.experiments.suite import run_suite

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
    except (ScenarioError, ScenarioFilesError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except RunInterrupted as e:
        print(f"\ninterrupted at t = {e.metrics.sim_time_s:.1f} s simulated: robots stopped, outputs so far in "
              f"{e.out_dir}", file=sys.stderr)
        return 0
    except (KeyboardInterrupt, asyncio.CancelledError):
        print("\ninterrupted again: stopped at once, this run's outputs not written", file=sys.stderr)
        return 0
