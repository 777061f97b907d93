"""An in-memory transport pair (a null modem for tests and benchmarks: no sockets, no threads)."""

from __future__ import annotations

from collections.abc import Callable

from arcos.transport.base import QueuedTransport

__all__ = ["MemoryTransport", "memory_pair"]


class MemoryTransport(QueuedTransport):
    """One end of a pair. Each ``write`` arrives whole as one chunk at the peer's ``read``.

    ``on_write`` (if set) is called with every chunk as it is written; benchmarks use it to time commands.
    """

    kind = "memory"

    def __init__(self) -> None:
        super().__init__()  # the incoming queue and the end-of-stream flag
        self.peer: MemoryTransport | None = None
        self._closed = False
        self.on_write: Callable[[bytes], None] | None = None
        self.bytes_written = 0

    async def write(self, data: bytes) -> None:
        if self._closed:
            raise ConnectionResetError("memory transport is closed")
        peer = self.peer
        if peer is None or peer._closed:
            raise ConnectionResetError("memory transport peer is closed")
        if data:
            self.bytes_written += len(data)
            peer._queue.put_nowait(bytes(data))
            if self.on_write is not None:
                self.on_write(data)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._queue.put_nowait(b"")
        if self.peer is not None and not self.peer._closed:
            self.peer._queue.put_nowait(b"")

    @property
    def closed(self) -> bool:
        return self._closed


def memory_pair() -> tuple[MemoryTransport, MemoryTransport]:
    """Two connected ends: (client side, robot side). Call inside a running event loop."""
    a, b = MemoryTransport(), MemoryTransport()
    a.peer, b.peer = b, a
    return a, b
