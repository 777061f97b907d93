"""The transport interface: bytes in, bytes out, with timeouts."""

from __future__ import annotations

import asyncio
from abc import ABC, abstractmethod

__all__ = ["DEFAULT_WRITE_TIMEOUT", "QueuedTransport", "Transport"]

DEFAULT_WRITE_TIMEOUT = 2.0  # wall seconds


class Transport(ABC):
    """A byte stream to the robot.

    ``read`` returns the next chunk of bytes as they arrived (any size, never a partial guarantee of frames),
    ``b""`` once at end of stream, and raises ``TimeoutError`` if nothing arrives within ``timeout`` wall
    seconds (``None``: wait indefinitely). ``write`` sends all bytes or raises ``TimeoutError`` /
    ``OSError``. ``close`` is idempotent and releases everything (sockets, threads) before returning.
    ``kind`` is "tcp", "serial" or "memory"; serial transports also have a ``baud`` and ``set_baud``.
    """

    kind: str = "stream"

    @abstractmethod
    async def write(self, data: bytes) -> None: ...

    @abstractmethod
    async def read(self, timeout: float | None = None) -> bytes: ...

    @abstractmethod
    def close(self) -> None: ...

    @property
    @abstractmethod
    def closed(self) -> bool: ...

    async def drain(self) -> None:
        """Wait until written bytes have left (serial: the UART); a no-op where writes are immediate."""
        return

    async def wait_closed(self) -> None:
        """Wait until the OS resources are released (TCP: the socket); a no-op by default."""
        return


class QueuedTransport(Transport):
    """A transport whose incoming chunks are put in ``_queue`` by someone else (the memory pair's peer, the
    serial reader thread, the pty robot end's reader callback); ``b""`` in the queue is the end of stream."""

    def __init__(self) -> None:
        self._queue: asyncio.Queue[bytes] = asyncio.Queue()
        self._eof = False

    async def read(self, timeout: float | None = None) -> bytes:
        if self._eof:
            return b""
        if timeout is None:
            data = await self._queue.get()
        else:
            async with asyncio.timeout(timeout):
                data = await self._queue.get()
        if not data:
            self._eof = True
        return data
