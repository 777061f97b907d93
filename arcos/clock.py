"""Clocks: the one source of time for every client timer.

A ``Clock`` gives ``now()`` in seconds and sleeps to an absolute time on that clock. Everything in the client
that waits (handshake timeouts, the 500 ms keep-alive, the lost-connection time, the task cycle) takes one,
so the same code runs on

* ``WallClock``: ``time.monotonic``;
* ``ScaledClock(speed)``: simulated time = ``speed`` × wall time since its ``epoch`` (when it was made), so that
  ``--speed 10`` runs the emulator and the controllers' cycles ten times faster on one shared clock;
* ``ManualClock``: time moves only when a test calls ``advance``; sleepers wake in deadline order.

``wall_timeout(clock, dt)`` is the OS-level timeout for a *network* wait of ``dt`` clock seconds: never shorter
in wall time than ``min(dt, floor)`` (``WALL_FLOOR``, 10 s), so that a scaled clock cannot turn the 2 s wait for
the first SIP into 0.2 s of wall time at ``--speed 10``.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import time
from typing import Protocol, runtime_checkable

__all__ = ["WALL_FLOOR", "Clock", "ManualClock", "ScaledClock", "WallClock", "wall_floor_extra", "wall_timeout"]

WALL_FLOOR = 10.0  # s: network waits are never shorter in wall time than min(nominal, WALL_FLOOR)


@runtime_checkable
class Clock(Protocol):
    """Seconds on some monotonic time line, and sleeping on it."""

    def now(self) -> float: ...

    async def sleep_until(self, t: float) -> None: ...

    async def sleep(self, dt: float) -> None: ...

    def to_wall(self, dt: float) -> float:
        """Wall-clock seconds that ``dt`` seconds of this clock take (for OS-level timeouts)."""
        ...


class WallClock:
    """Real time: ``time.monotonic()`` (the event loop's own clock on Linux)."""

    __slots__ = ()

    def now(self) -> float:
        return time.monotonic()

    async def sleep_until(self, t: float) -> None:
        await asyncio.sleep(max(0.0, t - time.monotonic()))

    async def sleep(self, dt: float) -> None:
        await asyncio.sleep(max(0.0, dt))

    def to_wall(self, dt: float) -> float:
        return dt


class ScaledClock:
    """Simulated time running ``speed`` times faster than the wall clock, starting at ``start`` (0).

    ``epoch`` is the ``time.monotonic()`` reading at which the clock reads ``start`` (by default the moment
    it was made). CLOCK_MONOTONIC is system-wide on Linux, so two processes that build a ``ScaledClock`` with
    the same ``speed``, ``start`` and ``epoch`` share one time line (the runner hands its epoch to controller
    processes as ``drive --clock-epoch``)."""

    __slots__ = ("epoch", "speed", "start")

    def __init__(self, speed: float = 1.0, start: float = 0.0, *, epoch: float | None = None) -> None:
        if not speed > 0.0:
            raise ValueError("speed must be positive")
        self.speed = float(speed)
        self.start = float(start)
        self.epoch = time.monotonic() if epoch is None else float(epoch)

    def now(self) -> float:
        return self.start + (time.monotonic() - self.epoch) * self.speed

    async def sleep_until(self, t: float) -> None:
        await asyncio.sleep(max(0.0, (t - self.now()) / self.speed))

    async def sleep(self, dt: float) -> None:
        await asyncio.sleep(max(0.0, dt / self.speed))

    def to_wall(self, dt: float) -> float:
        return dt / self.speed


class SleeperClock:
    """Time that moves only when told: sleepers wait in a heap by deadline, ties in the order they went to
    sleep. ``ManualClock`` (tests) and ``arcos.virtual.VirtualClock`` (virtual-time runs) move it."""

    def __init__(self, start: float = 0.0) -> None:
        self._now = float(start)
        self._seq = itertools.count()
        self._sleepers: list[tuple[float, int, asyncio.Future[None]]] = []

    def now(self) -> float:
        return self._now

    async def sleep_until(self, t: float) -> None:
        if t <= self._now:
            await asyncio.sleep(0)
            return
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._sleepers, (t, next(self._seq), fut))
        await fut

    async def sleep(self, dt: float) -> None:
        await self.sleep_until(self._now + dt)

    def to_wall(self, dt: float) -> float:
        """OS-level timeouts of network waits: generous, since these seconds take no wall time."""
        return 5.0

    def next_deadline(self) -> float | None:
        """The earliest time a sleeper waits for (None when nobody sleeps)."""
        while self._sleepers and self._sleepers[0][2].done():  # cancelled sleepers
            heapq.heappop(self._sleepers)
        return self._sleepers[0][0] if self._sleepers else None


class ManualClock(SleeperClock):
    """A clock for tests: ``now()`` changes only through ``advance``/``advance_to``.

    ``await clock.advance(dt)`` walks through every pending deadline up to ``now + dt`` in order, waking
    each sleeper and letting the event loop run a few rounds, so chains of sleeps (a cycle that sleeps to
    its next slot) behave as with real time. ``to_wall`` maps any duration to a short real timeout.
    """

    def __init__(self, start: float = 0.0, *, yields: int = 8) -> None:
        super().__init__(start)
        self._yields = yields

    @property
    def pending(self) -> int:
        return sum(not f.done() for _, _, f in self._sleepers)

    async def _settle(self) -> None:
        for _ in range(self._yields):
            await asyncio.sleep(0)

    async def advance_to(self, t: float) -> None:
        await self._settle()
        while self._sleepers and self._sleepers[0][0] <= t:
            when, _, fut = heapq.heappop(self._sleepers)
            self._now = max(self._now, when)
            if not fut.done():
                fut.set_result(None)
            await self._settle()
        self._now = max(self._now, t)
        await self._settle()

    def jump(self, dt: float) -> None:
        """Move time forward without waking anyone (a stall); the next ``advance`` wakes the overdue."""
        self._now += dt

    async def advance(self, dt: float) -> None:
        await self.advance_to(self._now + dt)


def wall_timeout(clock: Clock, dt: float, floor: float = WALL_FLOOR) -> float:
    """Wall seconds for an OS-level timeout of a network wait of ``dt`` clock seconds: ``clock.to_wall(dt)``,
    but never less than ``min(dt, floor)``. On a wall clock (or any clock at speed <= 1) this is ``dt``; at
    ``--speed 10`` a 2 s wait still gets 2 s of wall time."""
    return max(clock.to_wall(dt), min(dt, floor))


def wall_floor_extra(clock: Clock, dt: float, floor: float = WALL_FLOOR) -> float:
    """How many wall seconds longer than ``clock.to_wall(dt)`` a network wait of ``dt`` clock seconds must last
    to reach ``wall_timeout`` (0 on a wall clock and on a ``ManualClock``, whose ``to_wall`` is generous)."""
    return max(0.0, wall_timeout(clock, dt, floor) - clock.to_wall(dt))
