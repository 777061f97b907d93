"""Virtual time: the clock that jumps (``arcos.virtual``) against the clock that is stepped by polling.

    python bench/virtual_clock.py [--seed 0] [--no-demo] [--success-seeds 0-19]

The reference is a polled driver: an ``arcos.clock.ManualClock`` advanced by a task that lets the event loop
run 16 rounds after every wake-up (``polled_driver``); the order of events within an instant differs between
the two clocks, so single runs differ. Both run the same scenario and seed through
``controller.experiments.runner.run_scenario`` over real loopback TCP, one after the other in this process.
Every figure is given in wall time and in this process's CPU time (``time.process_time``: a virtual-time run
computes everything in this one process, so its CPU time is its cost, whatever else loads the machine).
Prints (docs/design.md, "What a virtual-time run costs"):

* the 8-robot circle swap (``scenarios/extra/eight-robot-circle.toml``): wall and CPU time on each clock, the
  ratio;
* the 16 runs of ``make demo`` (the 8 paper scenarios × dcf2 and dvsf2): wall and CPU time on each clock, the
  ratio;
* the cost of a robot-cycle on the jumping clock (the swap's CPU time over its robots × 40 ms cycles)
  against one loop cycle of the planner (``bench/planner.py``'s ``_loop_cycle_times``) plus a robot's share of
  the world steps and sonar casts of those 40 ms, each measured alone;
* with ``--success-seeds``: the paper scenarios' success count with dcf2 on both clocks over those seeds.

The last line is one JSON object of these figures.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

# run as ``python bench/virtual_clock.py``: this file's folder must not shadow the ``emulator`` package
if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the project root, for ``bench.*``

import numpy as np

from arcos.clock import ManualClock
from controller.experiments.metrics import RunMetrics
from controller.experiments.runner import RunOptions, run_blocking, run_scenario
from controller.planner import PlannerConfig
from emulator.scenario import Scenario, load_scenario
from emulator.world import World

ROOT = Path(__file__).resolve().parent.parent
SWAP = ROOT / "scenarios" / "extra" / "eight-robot-circle.toml"
PAPER = sorted((ROOT / "scenarios").glob("paper-*.toml"))
POLL_YIELDS = 16  # event-loop rounds the polled driver lets run after each wake-up
POLL_IDLE_S = 0.001  # how far the polled driver moves time when nobody sleeps


async def polled_driver(clock: ManualClock) -> None:
    """The reference: wake the earliest sleeper after letting the loop settle for ``POLL_YIELDS`` rounds."""
    while True:
        nxt = clock.next_deadline()
        await clock.advance_to(nxt if nxt is not None else clock.now() + POLL_IDLE_S)


async def _polled_run(scenario: Scenario, opts: RunOptions) -> RunMetrics:
    clock = ManualClock(yields=POLL_YIELDS)
    driver = asyncio.create_task(polled_driver(clock))
    try:
        metrics, _ = await run_scenario(scenario, opts, clock=clock)
    finally:
        driver.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await driver
    return metrics


def run_on(kind: str, scenario: Scenario, planner: str, seed: int) -> tuple[RunMetrics, float, float]:
    """One run on the ``jump`` or the ``poll`` clock: its metrics, its wall time and its CPU time."""
    t0, c0 = time.perf_counter(), time.process_time()
    if kind == "jump":
        m, _ = run_blocking(scenario, RunOptions(planner=planner, seed=seed, progress=False, virtual_time=True))
    else:
        m = asyncio.run(_polled_run(scenario, RunOptions(planner=planner, seed=seed, progress=False)))
    return m, time.perf_counter() - t0, time.process_time() - c0


def world_share_s(scenario: Scenario, cycle: float = 0.04, step: float = 0.02, sip: float = 0.1) -> float:
    """CPU seconds of a robot's share of one cycle's world work: ``cycle/step`` world steps and ``cycle/sip``
    sonar casts of the whole world (medians of 200 each), divided by its robots."""
    world = World.from_scenario(scenario, np.random.default_rng(0))
    steps: list[float] = []
    casts: list[float] = []
    for _ in range(200):
        t0 = time.process_time()
        world.step(step)
        t1 = time.process_time()
        world.all_sonar_ranges()
        steps.append(t1 - t0)
        casts.append(time.process_time() - t1)
    return (statistics.median(steps) * cycle / step + statistics.median(casts) * cycle / sip) / world.n


def planner_cycle_s() -> float:
    """CPU seconds of one loop cycle of the planner alone (``bench/planner.py``'s cycle), the mean of 500."""
    from bench.planner import _loop_cycle_times

    _loop_cycle_times(PlannerConfig(), 50)  # compile and warm
    c0 = time.process_time()
    _loop_cycle_times(PlannerConfig(), 500)
    return (time.process_time() - c0) / 500


def demo_times(kind: str, seed: int) -> tuple[float, float, int]:
    """Wall and CPU seconds of ``make demo``'s 16 runs on one clock, and how many succeeded."""
    wall = cpu = 0.0
    ok = 0
    for planner in ("dcf2", "dvsf2"):
        for path in PAPER:
            m, w, c = run_on(kind, load_scenario(path), planner, seed)
            wall, cpu, ok = wall + w, cpu + c, ok + m.success
    return wall, cpu, ok


def success_counts(seeds: list[int]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for kind in ("poll", "jump"):
        per = {}
        for path in PAPER:
            sc = load_scenario(path)
            per[sc.name] = sum(run_on(kind, sc, "dcf2", s)[0].success for s in seeds)
        out[kind] = {"successes": sum(per.values()), "runs": len(seeds) * len(PAPER), "per_scenario": per}
        print(f"success on the {kind} clock: {out[kind]['successes']} of {out[kind]['runs']} {per}")
    return out


def swap_figures(seed: int) -> dict[str, Any]:
    """The 8-robot swap on both clocks, and the robot-cycle against its parts measured alone (CPU time)."""
    swap = load_scenario(SWAP)
    fig: dict[str, Any] = {}
    for kind in ("poll", "jump"):
        m, wall, cpu = run_on(kind, swap, "dcf2", seed)
        fig[f"swap_{kind}"] = {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2), "sim_s": round(m.sim_time_s, 2),
                               "success": m.success}
        print(f"8-robot swap on the {kind} clock: {wall:.2f} s wall, {cpu:.2f} s CPU for {m.sim_time_s:.1f} s "
              f"simulated (success {m.success})")
    for unit in ("wall_s", "cpu_s"):
        fig[f"swap_speedup_{unit[:-2]}"] = round(fig["swap_poll"][unit] / fig["swap_jump"][unit], 2)
    robot_cycle = fig["swap_jump"]["cpu_s"] / (fig["swap_jump"]["sim_s"] / 0.04 * len(swap.robots))
    planner, world = planner_cycle_s(), world_share_s(swap)
    fig.update(robot_cycle_cpu_ms=round(robot_cycle * 1e3, 3), planner_cycle_cpu_ms=round(planner * 1e3, 3),
               world_share_cpu_ms=round(world * 1e3, 3),
               robot_cycle_over_alone=round(robot_cycle / (planner + world), 2))
    print(f"robot-cycle {robot_cycle * 1e3:.3f} ms CPU against planner cycle {planner * 1e3:.3f} ms + world share "
          f"{world * 1e3:.3f} ms alone: {fig['robot_cycle_over_alone']:.2f}x")
    return fig


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-demo", action="store_true", help="skip the 16 demo runs on both clocks")
    p.add_argument("--success-seeds", default="", help="e.g. 0-19: paper success counts on both clocks")
    args = p.parse_args(argv)
    run_on("jump", load_scenario(PAPER[0]), "dcf2", 0)  # numba caches and imports warm for both
    figures: dict[str, Any] = {"machine": "2-core VM", "seed": args.seed, **swap_figures(args.seed)}
    if not args.no_demo:
        for kind in ("poll", "jump"):
            wall, cpu, ok = demo_times(kind, args.seed)
            figures[f"demo_{kind}"] = {"wall_s": round(wall, 1), "cpu_s": round(cpu, 1), "successes": ok}
            print(f"make demo's 16 runs on the {kind} clock: {wall:.1f} s wall, {cpu:.1f} s CPU, {ok} of 16 "
                  "succeeded")
        for unit in ("wall_s", "cpu_s"):
            figures[f"demo_speedup_{unit[:-2]}"] = round(figures["demo_poll"][unit] / figures["demo_jump"][unit], 2)
    if args.success_seeds:
        from controller.experiments.sweep import parse_seeds

        figures["success"] = success_counts(parse_seeds(args.success_seeds))
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
