"""Virtual time that jumps: an event loop whose clock moves to the next deadline the moment every task waits.

A run on virtual time (the scenario runner's ``virtual_time``) keeps every byte on real loopback TCP sockets
but never waits on the wall clock for simulated time to pass. Three pieces:

* ``VirtualClock``: an ``arcos.clock.Clock`` whose ``now()`` moves only when the loop finds everyone idle;
  sleepers wait in a heap by deadline.
* ``InFlight``: the ledger of bytes written on the loop's loopback connections and not yet read at the other
  end (both ends live in this process). The TCP transports (``arcos.transport.tcp`` on the client side, the
  emulator's connections on the server side) report what they write, read and close to the ledger of the
  running loop (``in_flight_ledger``); a connect under way counts as traffic too.
* ``VirtualTimeLoop``: an ``asyncio.SelectorEventLoop`` with a selector that asks before every *blocking*
  ``select`` whether the loop is idle. asyncio calls ``select`` with a timeout of 0 whenever a callback is
  ready, so a non-zero timeout is the loop's own statement that no task can run. If the sockets have no
  event either and the ledger is empty (no byte on its way to a reader), the world is waiting for time
  alone: the clock jumps to its earliest deadline and wakes the sleepers of that instant, in the order they
  went to sleep, without any wall-clock wait and without polling. With bytes in flight the selector waits
  for the kernel to deliver them (a real ``select``), so a loaded machine delays a run but never reorders it.

Repeatable: a jump happens only once every byte written has been consumed, so each instant's work is done in
full before the next instant begins, whatever the kernel's timing; the same seed gives the same run.
"""

from __future__ import annotations

import asyncio
import heapq
import logging
import selectors
import time
from collections.abc import Callable, Coroutine, Hashable, Mapping
from typing import Any, TypeVar

from arcos.clock import SleeperClock

__all__ = ["InFlight", "VirtualClock", "VirtualTimeLoop", "in_flight_ledger", "run_virtual"]

log = logging.getLogger("arcos.virtual")

Address = Hashable  # a socket address as getsockname()/getpeername() give it
T = TypeVar("T")
STALL_WALL_S = 10.0  # wall seconds with bytes in flight and no progress before the ledger is written off


class VirtualClock(SleeperClock):
    """Simulated seconds that move only when the loop is idle (``VirtualTimeLoop``); sleepers wake in
    deadline order, ties in the order they went to sleep."""

    def __init__(self, start: float = 0.0) -> None:
        super().__init__(start)
        self.jumps = 0  # how many times time moved (for benchmarks)

    def wake_next(self) -> bool:
        """Jump to the earliest deadline and wake every sleeper of that instant; False when nobody sleeps."""
        t = self.next_deadline()
        if t is None:
            return False
        self._now = max(self._now, t)
        self.jumps += 1
        while self._sleepers and self._sleepers[0][0] <= t:
            _, _, fut = heapq.heappop(self._sleepers)
            if not fut.done():
                fut.set_result(None)
        return True


class InFlight:
    """Bytes written on in-process connections and not yet read by the receiving end, per direction.

    An end is named by its (local, peer) addresses; bytes from ``a`` to ``b`` are kept under ``(a, b)``.
    Bytes towards an end that has closed are written off, since no reader will count them."""

    def __init__(self) -> None:
        self._bytes: dict[tuple[Address, Address], int] = {}
        self._closed: set[tuple[Address, Address]] = set()
        self.total = 0  # bytes in flight over every connection
        self.connecting = 0  # connects under way
        self.progress = 0  # grows on every change (the stall guard watches it)

    @property
    def busy(self) -> bool:
        return self.total > 0 or self.connecting > 0

    def sent(self, local: Address, peer: Address, n: int) -> None:
        if n <= 0 or (peer, local) in self._closed:
            return
        key = (local, peer)
        self._bytes[key] = self._bytes.get(key, 0) + n
        self.total += n
        self.progress += 1

    def received(self, local: Address, peer: Address, n: int) -> None:
        key = (peer, local)
        have = self._bytes.get(key, 0)
        take = min(have, n)
        if take:
            self._bytes[key] = have - take
            self.total -= take
        self.progress += 1

    def closed(self, local: Address, peer: Address) -> None:
        """The end (local, peer) reads no more: what was on its way to it is written off."""
        self._closed.add((local, peer))
        self.total -= self._bytes.pop((peer, local), 0)
        self.progress += 1

    def write_off(self) -> None:
        """Forget everything in flight (the stall guard's last resort)."""
        self._bytes.clear()
        self.total = 0
        self.connecting = 0
        self.progress += 1


class _IdleSelector(selectors.BaseSelector):
    """A selector that, when asked to block, first asks ``on_idle`` to move time (True: it woke someone)."""

    def __init__(self, on_idle: Callable[[], bool]) -> None:
        self._inner = selectors.DefaultSelector()
        self._on_idle = on_idle

    def register(self, fileobj: Any, events: int, data: Any = None) -> selectors.SelectorKey:
        return self._inner.register(fileobj, events, data)

    def unregister(self, fileobj: Any) -> selectors.SelectorKey:
        return self._inner.unregister(fileobj)

    def modify(self, fileobj: Any, events: int, data: Any = None) -> selectors.SelectorKey:
        return self._inner.modify(fileobj, events, data)

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        if timeout is not None and timeout <= 0:
            return self._inner.select(0)  # a callback is ready: the loop is not idle
        ready = self._inner.select(0)
        if ready or self._on_idle():
            return ready
        # a real wait: for bytes in flight, a wall timer or outside I/O (at most 1 s, for the stall guard)
        return self._inner.select(1.0 if timeout is None else min(timeout, 1.0))

    def get_map(self) -> Mapping[Any, selectors.SelectorKey]:
        return self._inner.get_map()

    def close(self) -> None:
        self._inner.close()


class VirtualTimeLoop(asyncio.SelectorEventLoop):
    """The event loop of a virtual-time run: ``clock`` jumps when the loop is idle and ``in_flight`` is empty."""

    def __init__(self) -> None:
        self.clock = VirtualClock()
        self.in_flight = InFlight()
        self._stall_mark = (-1, 0.0)  # (ledger progress, wall time it was first seen)
        super().__init__(_IdleSelector(self._on_idle))

    def _on_idle(self) -> bool:
        """Called when no callback is ready and no socket has an event: move time if nothing is in flight."""
        if self.in_flight.busy and not self._stalled():
            return False  # bytes on their way: the selector waits for them for real
        return self.clock.wake_next()

    def _stalled(self) -> bool:
        """Bytes counted in flight that nobody has read for STALL_WALL_S: a peer that stopped reading without
        closing. Written off with a warning, so that the run goes on instead of hanging."""
        mark, since = self._stall_mark
        now = time.monotonic()
        if mark != self.in_flight.progress:
            self._stall_mark = (self.in_flight.progress, now)
            return False
        if now - since < STALL_WALL_S:
            return False
        log.warning("%d bytes in flight unread for %.0f s of wall time: written off", self.in_flight.total,
                    STALL_WALL_S)
        self.in_flight.write_off()
        return True


def in_flight_ledger() -> InFlight | None:
    """The running loop's ledger when it is a ``VirtualTimeLoop`` (None otherwise, and outside a loop)."""
    try:
        loop = asyncio.get_running_loop()
    except RuntimeError:
        return None
    return loop.in_flight if isinstance(loop, VirtualTimeLoop) else None


def run_virtual(main: Coroutine[Any, Any, T]) -> T:
    """``asyncio.run`` on a fresh ``VirtualTimeLoop``: ``run_virtual(coro)`` returns the coroutine's result."""
    with asyncio.Runner(loop_factory=VirtualTimeLoop) as runner:
        return runner.run(main)
