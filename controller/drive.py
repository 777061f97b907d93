"""``python -m controller drive``: connect to one robot and drive it to a goal with DC-F².

Exit status: 0 goal reached, 1 timeout, 2 cannot connect or lost the connection.

``--reconnect``: when the connection is lost, keep trying to connect again (backoff from 0.1 s doubling to 2 s,
on the clock) for up to ``--reconnect-timeout`` seconds, then resume driving to the same goal (exit 2 if no
connection could be made in that time). A new session's odometry starts at (0, 0, 0), so the goal is
re-expressed in the new frame: the last odometry pose of the old session is taken as where the new frame's
origin is (``goal_in_new_frame``). That is right when the robot stood still from the loss to the new session
(the emulator and a real robot's watchdog stop it when the link drops); it is wrong by however far the robot
moved after its last SIP (coasting while it decelerated: up to v²/2a, 0.27 m from 0.4 m/s on a P3-DX) and
wholly wrong if the robot was moved or the simulator restarted with a fresh world. ``--timeout`` is the time
for the whole drive, outages included.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import functools
import json
import logging
import math
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from arcos.client import RobotClient, connect_serial, connect_tcp
from arcos.clock import Clock, ScaledClock, WallClock
from arcos.errors import ArcosError, ConnectError
from controller.argtypes import at_least, finite_float, goal_point, positive_float, positive_int, seed, tcp_port
from controller.loop import ControlLoop, LoopResult, make_planner
from controller.planner import PlannerConfig, SettingsError
from controller.planner_args import add_planner_arguments, effective_settings
from controller.progress import DriveProgress
from controller.pso import compiled_kernel

__all__ = ["add_drive_arguments", "drive", "run_drive"]

log = logging.getLogger("controller.drive")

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


def make_clock(speed: float, epoch: float | None) -> Clock:
    """Wall clock at speed 1; a scaled clock otherwise, sharing ``epoch`` (time.monotonic of sim t = 0)."""
    if speed == 1.0 and epoch is None:
        return WallClock()
    return ScaledClock(speed, epoch=epoch)  # CLOCK_MONOTONIC is system-wide: every process shares one time line


async def drive(client: RobotClient, goal: tuple[float, float], *, planner: str = "dcf2", cycle_ms: float = 40.0,
                timeout: float = 120.0, seed: int = 0, config: PlannerConfig | None = None,
                on_loop: Callable[[ControlLoop], None] | None = None) -> LoopResult:
    """Enable motors and sonar, run the planner until the goal or the timeout, and stop the robot.

    ``config``: the planner's settings (default: its own preset); ``on_loop`` receives the control loop
    before it starts (the runner and SIGTERM use ``request_stop``)."""
    await client.enable_motors()
    await client.sonar_on()
    loop = ControlLoop(client, make_planner(planner, goal, config, seed=seed), period=cycle_ms / 1000.0,
                       timeout=timeout)
    if on_loop is not None:
        on_loop(loop)
    try:
        return await loop.run()
    finally:
        if not client.is_lost:
            with contextlib.suppress(ArcosError, OSError):
                await client.stop()


def goal_in_new_frame(pose: tuple[float, float, float], goal: tuple[float, float]) -> tuple[float, float]:
    """``goal`` (old odometry frame) in the frame of a new session whose odometry reads (0, 0, 0) where the old
    one read ``pose``."""
    px, py, pth = pose
    dx, dy = goal[0] - px, goal[1] - py
    c, s = math.cos(pth), math.sin(pth)
    return (c * dx + s * dy, -s * dx + c * dy)


async def _connect(args: argparse.Namespace, clock: Clock) -> RobotClient:
    if args.serial:
        return await connect_serial(args.serial, args.baud, clock=clock, lost_after=args.lost_after)
    return await connect_tcp(args.host, args.port, clock=clock, lost_after=args.lost_after)


async def reconnect(args: argparse.Namespace, clock: Clock, *, first_delay: float = 0.1,
                    max_delay: float = 2.0) -> RobotClient | None:
    """Try to connect until ``args.reconnect_timeout`` clock seconds have passed (None then), with a backoff
    doubling from ``first_delay`` to ``max_delay`` between attempts."""
    give_up = clock.now() + args.reconnect_timeout
    delay = first_delay
    attempts = 0
    while True:
        attempts += 1
        try:
            client = await _connect(args, clock)
        except (ConnectError, OSError) as e:
            log.info("reconnect attempt %d failed: %s", attempts, e)
        else:
            log.info("reconnected after %d attempts", attempts)
            return client
        now = clock.now()
        if now >= give_up:
            return None
        await clock.sleep(min(delay, give_up - now))
        delay = min(delay * 2.0, max_delay)


async def run_drive(args: argparse.Namespace) -> int:
    goal: tuple[float, float] = args.goal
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
    task = asyncio.current_task()
    loop = asyncio.get_running_loop()
    controls: list[ControlLoop] = []
    running = [False]
    signalled = False

    def on_signal() -> None:
        # Stop the loop gracefully while it runs (the robot is stopped, the statistics are kept); cancel when
        # no loop runs (not started yet, or reconnecting) or a second signal comes.
        nonlocal signalled
        if controls and running[0] and not signalled:
            controls[-1].request_stop()
        elif task is not None:
            task.cancel()
        signalled = True

    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError):
            loop.add_signal_handler(sig, on_signal)
    result: LoopResult | None = None
    reconnects = 0
    t_end = clock.now() + args.timeout
    current: RobotClient | None = client
    try:
        while True:
            assert current is not None
            running[0] = True
            try:
                result = await drive(current, goal, planner=args.planner, cycle_ms=args.cycle_ms,
                                     timeout=max(0.0, t_end - clock.now()), seed=args.seed, config=config,
                                     on_loop=functools.partial(_watch_loop, controls, getattr(args, "verbose", False)))
            finally:
                running[0] = False
            if not (result.lost and args.reconnect) or signalled:
                break
            pose = result.final_pose
            print(f"connection lost at odometry ({pose[0]:.2f}, {pose[1]:.2f}); reconnecting", file=sys.stderr)
            with contextlib.suppress(ArcosError, OSError):
                await current.close()
            current = await reconnect(args, clock)
            if current is None:
                print(f"error: connection lost; no reconnection within {args.reconnect_timeout:.0f} s",
                      file=sys.stderr)
                return EXIT_NO_LINK
            reconnects += 1
            if all(math.isfinite(c) for c in pose):
                goal = goal_in_new_frame(pose, goal)
            log.info("resuming: goal (%.2f, %.2f) in the new odometry frame", *goal)
    except asyncio.CancelledError:
        print("interrupted: robot stopped", file=sys.stderr)
        return 0
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):  # leave the loop as we found it (tests run drive in theirs)
            with contextlib.suppress(NotImplementedError):
                loop.remove_signal_handler(sig)
        if current is not None:
            with contextlib.suppress(ArcosError, OSError):
                await current.close()
        if args.result_json is not None and result is not None:
            args.result_json.write_text(json.dumps(_result_dict(result)))  # the runner reads it as a LoopResult
    return _report(result, args.timeout, signalled, reconnects)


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


def _watch_loop(controls: list[ControlLoop], verbose: bool, lp: ControlLoop) -> None:
    """Keep the loop for the signal handler; with ``-v``, report progress once a second."""
    controls.append(lp)
    if verbose:
        lp.on_cycle = DriveProgress()


def _result_dict(r: LoopResult) -> dict[str, object]:
    return {k: getattr(r, k) for k in r.__dataclass_fields__}
