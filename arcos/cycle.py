"""``TaskCycle``: a periodic callback at a fixed period on an injected clock.

The cycle sleeps to deadlines: slot k is due at ``start + k·period`` (``next += period``), never "sleep one
period after the work", so compute time does not accumulate as drift. After a stall longer than a period
the missed slots are skipped (and counted in ``skipped``) instead of being run back to back. For each run
the cycle keeps

* the compute time (wall clock, ``time.perf_counter``), and ``overruns``: runs whose compute time exceeded
  the period;
* the lateness: clock time between the slot's deadline and the moment the callback started.

Both are kept in bounded windows with ``p50``/``p99``/``max`` helpers (``CycleStats``). The callback may
be a plain function or a coroutine function; it receives a ``Tick``.

Freshness. ARIA chains its cycle to SIP arrival: the robot task runs right after each SIP. Ours runs on
its own clock (40 ms for DC-F², ARIA's default is 100 ms) while SIPs still come every 100 ms, so most
ticks see a state they have already seen. A callback knows how fresh its input is from the state itself:
``state.sip_time`` is the clock time the SIP was decoded, ``state.age(tick.now)`` (or
``client.state_age()``) is how old it is, and ``state.sip_count`` changes exactly when a new SIP arrived.
A controller can therefore extrapolate the pose over ``age`` or skip the work when nothing is new.
"""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import math
import time
from collections import deque
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

from arcos.clock import Clock, WallClock

__all__ = ["ARIA_PERIOD", "DCF2_PERIOD", "CycleStats", "TaskCycle", "Tick", "percentile"]

DCF2_PERIOD = 0.040
ARIA_PERIOD = 0.100


def percentile(values: deque[float] | list[float], q: float) -> float:
    """Nearest-rank percentile (q in 0..100); NaN for no values."""
    if not values:
        return math.nan
    s = sorted(values)
    k = max(0, min(len(s) - 1, math.ceil(q / 100.0 * len(s)) - 1))
    return s[k]


@dataclass(frozen=True, slots=True)
class Tick:
    """One run of the cycle: its index, the slot's deadline and the clock time it started (clock s)."""

    index: int
    deadline: float
    now: float

    @property
    def lateness(self) -> float:
        return self.now - self.deadline


class CycleStats:
    """Counters and bounded sample windows of a cycle."""

    def __init__(self, window: int = 100_000) -> None:
        self.runs = 0
        self.overruns = 0
        self.skipped = 0
        self.compute: deque[float] = deque(maxlen=window)  # wall s
        self.lateness: deque[float] = deque(maxlen=window)  # clock s

    def compute_p50(self) -> float:
        return percentile(self.compute, 50)

    def compute_p99(self) -> float:
        return percentile(self.compute, 99)

    def compute_max(self) -> float:
        return max(self.compute, default=math.nan)

    def lateness_p50(self) -> float:
        return percentile(self.lateness, 50)

    def lateness_p99(self) -> float:
        return percentile(self.lateness, 99)

    def lateness_max(self) -> float:
        return max(self.lateness, default=math.nan)

    def summary(self) -> dict[str, float]:
        return {
            "runs": self.runs, "overruns": self.overruns, "skipped": self.skipped,
            "compute_p50": self.compute_p50(), "compute_p99": self.compute_p99(), "compute_max": self.compute_max(),
            "lateness_p50": self.lateness_p50(), "lateness_p99": self.lateness_p99(),
            "lateness_max": self.lateness_max(),
        }


TickCallback = Callable[[Tick], "Awaitable[object] | object"]


class TaskCycle:
    """Run ``callback(tick)`` every ``period`` clock seconds.

    ``await cycle.run()`` runs until ``stop()`` (or ``max_runs``); an exception in the callback stops the
    cycle and propagates. ``start()`` runs it as a task; ``await cycle.aclose()`` stops and awaits it.
    """

    def __init__(self, period: float, callback: TickCallback, *, clock: Clock | None = None,
                 max_runs: int | None = None, window: int = 100_000, name: str = "task-cycle") -> None:
        if not period > 0.0:
            raise ValueError("period must be positive")
        self.period = float(period)
        self.callback = callback
        self.clock: Clock = clock or WallClock()
        self.max_runs = max_runs
        self.name = name
        self.stats = CycleStats(window)
        self._stop = False
        self._task: asyncio.Task[None] | None = None
        self._is_async = inspect.iscoroutinefunction(callback)

    def stop(self) -> None:
        self._stop = True

    @property
    def running(self) -> bool:
        return self._task is not None and not self._task.done()

    def start(self) -> asyncio.Task[None]:
        if self._task is None or self._task.done():
            self._stop = False
            self._task = asyncio.create_task(self.run(), name=self.name)
        return self._task

    async def aclose(self) -> None:
        self.stop()
        t = self._task
        if t is not None and not t.done():
            t.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await t

    async def run(self) -> None:
        clock = self.clock
        period = self.period
        stats = self.stats
        start = clock.now()
        slot = 0
        while not self._stop:
            deadline = start + slot * period
            await clock.sleep_until(deadline)
            if self._stop:
                break
            now = clock.now()
            stats.lateness.append(now - deadline)
            t0 = time.perf_counter()
            result = self.callback(Tick(stats.runs, deadline, now))
            if self._is_async or inspect.isawaitable(result):
                await result  # type: ignore[misc]
            dt = time.perf_counter() - t0
            stats.compute.append(dt)
            stats.runs += 1
            if dt > clock.to_wall(period):
                stats.overruns += 1
            if self.max_runs is not None and stats.runs >= self.max_runs:
                break
            slot += 1
            after = clock.now()
            behind = math.floor((after - start) / period) - slot  # slots whose deadline already passed
            if behind >= 1:
                stats.skipped += behind
                slot += behind
