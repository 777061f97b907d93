"""TaskCycle on a manual clock (exact) and on the wall clock (no tight timing assertions)."""

from __future__ import annotations

import asyncio
import math
import time

import pytest

from arcos import ManualClock, TaskCycle, Tick, WallClock
from arcos.cycle import percentile


async def test_deadlines_on_manual_clock():
    clock = ManualClock()
    ticks: list[Tick] = []
    cycle = TaskCycle(0.04, ticks.append, clock=clock)
    task = cycle.start()
    await clock.advance(0.4)
    cycle.stop()
    await clock.advance(0.04)
    await task
    assert [t.index for t in ticks] == list(range(len(ticks)))
    assert len(ticks) in (10, 11)
    assert [t.deadline for t in ticks] == pytest.approx([0.04 * k for k in range(len(ticks))])
    assert all(t.lateness == 0.0 for t in ticks)
    assert cycle.stats.overruns == 0 and cycle.stats.skipped == 0 and cycle.stats.runs == len(ticks)
    assert cycle.stats.lateness_max() == 0.0


async def test_stall_skips_missed_slots():
    clock = ManualClock()
    seen: list[Tick] = []

    def cb(t: Tick) -> None:
        seen.append(t)
        if t.index == 2:
            clock.jump(0.21)  # a 210 ms stall inside the third run: slots 3..7 are overdue

    cycle = TaskCycle(0.04, cb, clock=clock, max_runs=6)
    task = cycle.start()
    await clock.advance(1.0)
    await task
    deadlines = [round(t.deadline / 0.04) for t in seen]
    assert deadlines[:3] == [0, 1, 2]
    assert deadlines[3] == 7  # the latest overdue slot runs, late; the others are skipped
    assert cycle.stats.skipped == 4
    assert seen[3].lateness == pytest.approx(0.29 - 0.28)
    assert deadlines[4:] == [8, 9]


async def test_async_callback_and_max_runs():
    clock = ManualClock()
    n = 0

    async def cb(t: Tick) -> None:
        nonlocal n
        await asyncio.sleep(0)
        n += 1

    cycle = TaskCycle(0.1, cb, clock=clock, max_runs=3)
    task = cycle.start()
    await clock.advance(1.0)
    await task
    assert n == 3 and cycle.stats.runs == 3


async def test_overruns_counted_on_wall_clock():
    def slow(t: Tick) -> None:
        time.sleep(0.03)

    cycle = TaskCycle(0.01, slow, clock=WallClock(), max_runs=4)
    await asyncio.wait_for(cycle.run(), 5.0)
    assert cycle.stats.overruns == 4
    assert cycle.stats.compute_p50() >= 0.03
    assert cycle.stats.skipped >= 2
    s = cycle.stats.summary()
    assert s["runs"] == 4 and s["lateness_max"] >= 0.0


async def test_exception_stops_the_cycle():
    clock = ManualClock()

    def boom(t: Tick) -> None:
        if t.index == 1:
            raise RuntimeError("boom")

    cycle = TaskCycle(0.04, boom, clock=clock)
    task = cycle.start()
    await clock.advance(0.2)
    with pytest.raises(RuntimeError):
        await task


async def test_aclose_cancels_a_waiting_cycle():
    clock = ManualClock()
    cycle = TaskCycle(0.04, lambda t: None, clock=clock)
    cycle.start()
    await clock.advance(0.05)
    assert cycle.running
    await cycle.aclose()
    assert not cycle.running


def test_percentile():
    assert math.isnan(percentile([], 50))
    vals = [float(i) for i in range(1, 101)]
    assert percentile(vals, 50) == 50.0 and percentile(vals, 99) == 99.0 and percentile(vals, 100) == 100.0
    with pytest.raises(ValueError):
        TaskCycle(0.0, lambda t: None)
