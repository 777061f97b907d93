"""``python -m controller drive``: connect to one robot and drive it to a goal with DC-F² (SPEC).

Exit status: 0 goal reached, 1 timeout, 2 cannot connect or lost the connection.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from arcos.client import RobotClient, connect_serial, connect_tcp
from arcos.clock import Clock, ScaledClock, WallClock
from arcos.errors import ArcosError, ConnectError
from controller.loop import ControlLoop, LoopResult, make_planner

__all__ = ["add_drive_arguments", "drive", "run_drive"]

log = logging.getLogger("controller.drive")

EXIT_REACHED, EXIT_TIMEOUT, EXIT_NO_LINK = 0, 1, 2


def add_drive_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="emulator or MobileSim host (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8101, help="robot TCP port (default 8101)")
    p.add_argument("--serial", metavar="DEVICE", help="drive a real Pioneer on this serial port instead of TCP")
    p.add_argument("--baud", type=int, default=9600, help="serial baud rate to sync at (default 9600)")
    p.add_argument("--goal", required=True, help="X,Y in metres, in the robot's odometry frame")
    p.add_argument("--planner", choices=("dcf2", "dvsf2"), default="dcf2")
    p.add_argument("--cycle-ms", type=float, default=40.0, help="control period (default 40 ms, paper §IV)")
    p.add_argument("--timeout", type=float, default=120.0, help="give up after this many seconds")
    p.add_argument("--lost-after", type=float, default=1.0, help="no SIP for this long = connection lost (s)")
    p.add_argument("--seed", type=int, default=0, help="seed of the PSO's random generator")
    p.add_argument("--speed", type=float, default=1.0, help=argparse.SUPPRESS)  # scaled clock (runner)
    p.add_argument("--clock-epoch", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--result-json", type=Path, default=None, help=argparse.SUPPRESS)


def parse_goal(text: str) -> tuple[float, float]:
    try:
        xs, ys = text.split(",")
        return float(xs), float(ys)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--goal wants X,Y in metres, got {text!r}") from None


def make_clock(speed: float, epoch: float | None) -> Clock:
    """Wall clock at speed 1; a scaled clock otherwise, sharing ``epoch`` (time.monotonic of sim t = 0)."""
    if speed == 1.0 and epoch is None:
        return WallClock()
    clock = ScaledClock(speed)
    if epoch is not None:
        clock._t0 = epoch  # CLOCK_MONOTONIC is system-wide: every process shares one scaled time line
    return clock


async def drive(client: RobotClient, goal: tuple[float, float], *, planner: str = "dcf2", cycle_ms: float = 40.0,
                timeout: float = 120.0, seed: int = 0,
                on_loop: Callable[[ControlLoop], None] | None = None) -> LoopResult:
    """Enable motors and sonar, run the planner until the goal or the timeout, and stop the robot.

    ``on_loop`` receives the control loop before it starts (the runner and SIGTERM use ``request_stop``)."""
    await client.enable_motors()
    await client.sonar_on()
    loop = ControlLoop(client, make_planner(planner, goal, seed=seed), period=cycle_ms / 1000.0, timeout=timeout)
    if on_loop is not None:
        on_loop(loop)
    try:
        return await loop.run()
    finally:
        if not client.is_lost:
            with contextlib.suppress(ArcosError, OSError):
                await client.stop()


async def run_drive(args: argparse.Namespace) -> int:
    goal = parse_goal(args.goal)
    clock = make_clock(args.speed, args.clock_epoch)
    try:
        if args.serial:
            conn = connect_serial(args.serial, args.baud, clock=clock, lost_after=args.lost_after)
        else:
            conn = connect_tcp(args.host, args.port, clock=clock, lost_after=args.lost_after)
        client = await conn
    except (ConnectError, OSError) as e:
        print(f"error: cannot connect: {e}", file=sys.stderr)
        return EXIT_NO_LINK
    task = asyncio.current_task()
    loop = asyncio.get_running_loop()
    controls: list[ControlLoop] = []
    signalled = False

    def on_signal() -> None:
        # Stop the loop gracefully once it runs (the robot is stopped, the statistics are kept); cancel only
        # when it has not started yet or a second signal comes.
        nonlocal signalled
        if controls and not signalled:
            controls[0].request_stop()
        elif task is not None:
            task.cancel()
        signalled = True

    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError):
            loop.add_signal_handler(sig, on_signal)
    result: LoopResult | None = None
    try:
        result = await drive(client, goal, planner=args.planner, cycle_ms=args.cycle_ms, timeout=args.timeout,
                             seed=args.seed, on_loop=controls.append)
    except asyncio.CancelledError:
        print("interrupted: robot stopped", file=sys.stderr)
        return 0
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):  # leave the loop as we found it (tests run drive in theirs)
            with contextlib.suppress(NotImplementedError):
                loop.remove_signal_handler(sig)
        with contextlib.suppress(ArcosError, OSError):
            await client.close()
        if args.result_json is not None and result is not None:
            args.result_json.write_text(json.dumps(_result_dict(result)))
    if result.lost:
        print("error: connection lost; robot told to stop", file=sys.stderr)
        return EXIT_NO_LINK
    x, y, _ = result.final_pose
    if signalled and not result.reached:
        print("interrupted: robot stopped", file=sys.stderr)
        return 0
    if result.reached:
        print(f"goal reached at ({x:.2f}, {y:.2f}) in {result.cycles} cycles, "
              f"cycle p99 {result.cycle_ms_p99:.2f} ms")
        return EXIT_REACHED
    print(f"timeout after {args.timeout:.0f} s at ({x:.2f}, {y:.2f})", file=sys.stderr)
    return EXIT_TIMEOUT


def _result_dict(r: LoopResult) -> dict[str, object]:
    return {k: getattr(r, k) for k in r.__dataclass_fields__}
