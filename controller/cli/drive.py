"""``python -m controller drive``: connect to one robot and drive it to a goal with DC-F².

Exit status: 0 goal reached, 1 timeout, 2 cannot connect or lost the connection. ``--reconnect`` keeps driving
to the same goal across lost connections (``controller.control.drive.ReconnectingDrive``, which says how the
goal is carried into the new session's odometry frame); ``--timeout`` covers the whole drive, outages included.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys
from pathlib import Path

from arcos.client import RobotClient, connect_serial, connect_tcp
from arcos.clock import Clock
from arcos.errors import ArcosError, ConnectError
from controller.cli.argtypes import at_least, finite_float, goal_point, positive_float, positive_int, seed, tcp_port
from controller.cli.planner_options import add_planner_arguments
from controller.cli.progress import DriveProgress
from controller.control.drive import DriveOutcome, DriveParams, ReconnectingDrive, make_clock
from controller.control.loop import ControlLoop, LoopResult
from controller.planner import SettingsError
from controller.planner.overrides import effective_settings
from controller.planner.pso import compiled_kernel

__all__ = ["add_drive_arguments", "run_drive"]

EXIT_REACHED, EXIT_TIMEOUT, EXIT_NO_LINK = 0, 1, 2


def add_drive_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="emulator or MobileSim host")
    p.add_argument("--port", type=tcp_port, default=8101, help="robot TCP port (1..65535)")
    p.add_argument("--serial", metavar="DEVICE", help="drive a real Pioneer on this serial port instead of TCP")
    p.add_argument("--baud", type=positive_int, default=9600, help="serial baud rate to sync at")
    p.add_argument("--goal", required=True, type=goal_point, metavar="X,Y",
                   help="goal in metres, in the robot's odometry frame (it starts at 0,0 facing +x)")
    add_planner_arguments(p)
    p.add_argument("--cycle-ms", type=positive_float, default=40.0, help="control period in ms (paper §IV)")
    p.add_argument("--timeout", type=positive_float, default=120.0,
                   help="give up (exit 1) after this many seconds, reconnections included")
    p.add_argument("--lost-after", type=positive_float, default=1.0,
                   help="seconds without a SIP after which the connection counts as lost")
    p.add_argument("--seed", type=seed, default=0, help="seed of the PSO's random generator")
    p.add_argument("--reconnect", action="store_true",
                   help="on a lost connection, reconnect (with backoff) and resume driving to the goal")
    p.add_argument("--reconnect-timeout", type=at_least(0.0), default=30.0, metavar="S",
                   help="with --reconnect: give up (exit 2) after this many seconds without a connection")
    p.add_argument("--speed", type=positive_float, default=1.0, help=argparse.SUPPRESS)  # scaled clock (runner)
    p.add_argument("--clock-epoch", type=finite_float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--result-json", type=Path, default=None, help=argparse.SUPPRESS)


async def _connect(args: argparse.Namespace, clock: Clock) -> RobotClient:
    if args.serial:
        return await connect_serial(args.serial, args.baud, clock=clock, lost_after=args.lost_after)
    return await connect_tcp(args.host, args.port, clock=clock, lost_after=args.lost_after)


def _make_drive(args: argparse.Namespace, clock: Clock, params: DriveParams) -> ReconnectingDrive:
    def on_loop(lp: ControlLoop) -> None:
        if getattr(args, "verbose", False):
            lp.on_cycle = DriveProgress()  # with -v, progress once a second

    def on_lost(pose: tuple[float, float, float]) -> None:
        print(f"connection lost at odometry ({pose[0]:.2f}, {pose[1]:.2f}); reconnecting", file=sys.stderr)

    return ReconnectingDrive(lambda: _connect(args, clock), clock, args.goal, params,
                             reconnect_timeout=args.reconnect_timeout if args.reconnect else None,
                             on_loop=on_loop, on_lost=on_lost)


async def run_drive(args: argparse.Namespace) -> int:
    try:
        _preset, config = effective_settings(args.planner, args.preset, {}, args.overrides)
    except SettingsError as e:
        print(f"error: --set {e}", file=sys.stderr)
        return EXIT_NO_LINK
    compiled_kernel()  # the planner's kernels before the robot is connected, not in its first cycle
    clock = make_clock(args.speed, args.clock_epoch)
    try:
        client = await _connect(args, clock)
    except (ConnectError, OSError) as e:
        print(f"error: cannot connect: {e}", file=sys.stderr)
        return EXIT_NO_LINK
    params = DriveParams(args.planner, args.cycle_ms, args.timeout, args.seed, config)
    session = _make_drive(args, clock, params)
    task = asyncio.current_task()
    loop = asyncio.get_running_loop()
    signalled = False

    def on_signal() -> None:
        # Stop the loop gracefully while it runs (the robot is stopped, the statistics are kept); cancel when
        # no loop runs (not started yet, or reconnecting) or a second signal comes.
        nonlocal signalled
        if (signalled or not session.request_stop()) and task is not None:
            task.cancel()
        signalled = True

    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError):
            loop.add_signal_handler(sig, on_signal)
    outcome: DriveOutcome | None = None
    try:
        outcome = await session.run(client)
    except asyncio.CancelledError:
        print("interrupted: robot stopped", file=sys.stderr)
        return 0
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):  # leave the loop as we found it (tests run drive in theirs)
            with contextlib.suppress(NotImplementedError):
                loop.remove_signal_handler(sig)
        if session.client is not None:
            with contextlib.suppress(ArcosError, OSError):
                await session.client.close()
        if args.result_json is not None and outcome is not None:
            args.result_json.write_text(json.dumps(_result_dict(outcome.result)))  # the runner reads it back
    if outcome.gave_up:
        print(f"error: connection lost; no reconnection within {args.reconnect_timeout:.0f} s", file=sys.stderr)
        return EXIT_NO_LINK
    return _report(outcome.result, args.timeout, signalled, outcome.reconnects)


def _report(result: LoopResult, timeout: float, signalled: bool, reconnects: int) -> int:
    """The drive's last line and its exit status."""
    if result.lost:
        print("error: connection lost; robot told to stop", file=sys.stderr)
        return EXIT_NO_LINK
    x, y, _ = result.final_pose
    if signalled and not result.reached:
        print("interrupted: robot stopped", file=sys.stderr)
        return 0
    if result.reached:
        again = f" after {reconnects} reconnection{'s' if reconnects != 1 else ''}" if reconnects else ""
        print(f"goal reached at ({x:.2f}, {y:.2f}) in {result.cycles} cycles{again}, "
              f"cycle p99 {result.cycle_ms_p99:.2f} ms")
        return EXIT_REACHED
    print(f"timeout after {timeout:.0f} s at ({x:.2f}, {y:.2f})", file=sys.stderr)
    return EXIT_TIMEOUT


def _result_dict(r: LoopResult) -> dict[str, object]:
    return {k: getattr(r, k) for k in r.__dataclass_fields__}
