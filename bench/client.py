"""Benchmark: the 40 ms task cycle's lateness and the command-to-wire time of the robot client.

Against ``SimpleRobot`` over the in-memory transport pair on the real wall clock (SIPs every 100 ms):

0. a bare asyncio deadline loop (no arcos) for ``--baseline-seconds``: the machine's scheduling noise;
1. an idle callback on a 40 ms ``TaskCycle`` for ``--duration`` s (default 30): lateness p50/p99/max;
2. ``--command-seconds`` (default 5) of a 40 ms cycle whose callback reads the state and sends VEL+RVEL
   (``client.drive``): the time from the call to its bytes being written (the memory transport's write hook),
   and that cycle's lateness.

Prints progress to stderr and ONE JSON object on the last line of stdout. Times in milliseconds.
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the project root, for ``tests.simple_robot``

from arcos.client import RobotClient
from arcos.clock import WallClock
from arcos.cycle import TaskCycle, Tick, percentile
from arcos.transport.memory import memory_pair
from tests.simple_robot import SimpleRobot


def _ms(x: float) -> float:
    return round(x * 1000.0, 4)


async def baseline(seconds: float, period: float = 0.040) -> list[float]:
    """A bare asyncio deadline loop, no arcos: the machine's own scheduling noise, for comparison."""
    late: list[float] = []
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < seconds:
        k += 1
        deadline = t0 + k * period
        await asyncio.sleep(max(0.0, deadline - time.monotonic()))
        late.append(time.monotonic() - deadline)
    return late


async def run(duration: float, command_seconds: float, baseline_seconds: float) -> dict[str, object]:
    print(f"bare asyncio loop for {baseline_seconds:.0f} s", file=sys.stderr)
    base = await baseline(baseline_seconds)
    clock = WallClock()
    robot = SimpleRobot(clock=clock)
    ct, rt = memory_pair()
    serve = asyncio.create_task(robot.serve(rt))
    client = RobotClient(ct, clock=clock)
    await client.connect(timeout=5.0)
    try:
        print(f"connected to {client.identity}; idle cycle for {duration:.0f} s", file=sys.stderr)
        idle = TaskCycle(0.040, lambda t: None, clock=clock)
        task = idle.start()
        await asyncio.sleep(duration)
        idle.stop()
        await task

        print(f"commands for {command_seconds:.0f} s", file=sys.stderr)
        call_times: list[float] = []
        write_delays: list[float] = []
        pending: list[float] = []

        def on_write(data: bytes) -> None:
            if pending:
                write_delays.append(time.perf_counter() - pending.pop())

        ct.on_write = on_write
        ages: list[float] = []

        async def control(t: Tick) -> None:
            st = client.state
            ages.append(st.age(t.now))
            v = 0.2 * math.sin(t.index / 10.0)
            pending.append(time.perf_counter())
            call_times.append(pending[-1])
            await client.drive(v, 0.1)

        busy = TaskCycle(0.040, control, clock=clock)
        task = busy.start()
        await asyncio.sleep(command_seconds)
        busy.stop()
        await task
        ct.on_write = None
        await client.drive(0.0, 0.0)
    finally:
        await client.close()
        await asyncio.wait_for(serve, 2.0)

    s, b = idle.stats, busy.stats
    return {
        "bench": "arcos.client",
        "transport": "memory",
        "clock": "wall",
        "period_ms": 40.0,
        "python": platform.python_version(),
        "idle_cycle": {
            "seconds": duration, "runs": s.runs, "overruns": s.overruns, "skipped": s.skipped,
            "lateness_p50_ms": _ms(s.lateness_p50()), "lateness_p99_ms": _ms(s.lateness_p99()),
            "lateness_max_ms": _ms(s.lateness_max()),
        },
        "command_cycle": {
            "seconds": command_seconds, "runs": b.runs, "overruns": b.overruns, "skipped": b.skipped,
            "lateness_p50_ms": _ms(b.lateness_p50()), "lateness_p99_ms": _ms(b.lateness_p99()),
            "lateness_max_ms": _ms(b.lateness_max()), "compute_p50_ms": _ms(b.compute_p50()),
            "compute_p99_ms": _ms(b.compute_p99()),
            "state_age_p50_ms": _ms(percentile(ages, 50)), "state_age_max_ms": _ms(max(ages, default=math.nan)),
        },
        "command_to_write": {
            "samples": len(write_delays), "p50_ms": _ms(percentile(write_delays, 50)),
            "p99_ms": _ms(percentile(write_delays, 99)), "max_ms": _ms(max(write_delays, default=math.nan)),
        },
        "baseline_bare_asyncio_40ms": {
            "seconds": baseline_seconds, "runs": len(base), "lateness_p50_ms": _ms(percentile(base, 50)),
            "lateness_p99_ms": _ms(percentile(base, 99)), "lateness_max_ms": _ms(max(base, default=math.nan)),
        },
        "load_average_1min": round(os.getloadavg()[0], 2),
        "target_lateness_p99_ms": 2.0,
        "target_met": s.lateness_p99() < 0.002,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--duration", type=float, default=30.0, help="seconds of the idle 40 ms cycle (>= 30)")
    ap.add_argument("--command-seconds", type=float, default=5.0, help="seconds of the commanding cycle")
    ap.add_argument("--baseline-seconds", type=float, default=5.0,
                    help="seconds of a bare asyncio loop measured first, as the machine's noise floor")
    args = ap.parse_args(argv)
    gc.collect()
    result = asyncio.run(run(args.duration, args.command_seconds, args.baseline_seconds))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
