"""TCP transport over asyncio streams; every await has a timeout."""

from __future__ import annotations

import asyncio
import socket

from arcos.errors import ConnectError
from arcos.transport.base import DEFAULT_WRITE_TIMEOUT, Transport
from arcos.virtual import InFlight, in_flight_ledger

__all__ = ["TcpTransport"]

_HIGH_WATER = 64 * 1024  # drain only when this much is queued in the socket's write buffer
_CHUNK = 65536
_LIMIT = 2**16  # the stream reader's buffer limit (asyncio's default)


class _CountingProtocol(asyncio.StreamReaderProtocol):
    """asyncio's stream protocol that also reports every chunk the socket delivers, and the end of the
    stream, to a virtual-time ledger (``arcos.virtual.InFlight``)."""

    def __init__(self, reader: asyncio.StreamReader, ledger: InFlight) -> None:
        super().__init__(reader)
        self._ledger = ledger
        self._ends: tuple[object, object] = (None, None)

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self._ends = (transport.get_extra_info("sockname"), transport.get_extra_info("peername"))
        super().connection_made(transport)

    def data_received(self, data: bytes) -> None:
        self._ledger.received(*self._ends, len(data))
        super().data_received(data)

    def eof_received(self) -> bool | None:
        self._ledger.closed(*self._ends)
        return super().eof_received()

    def connection_lost(self, exc: Exception | None) -> None:
        self._ledger.closed(*self._ends)
        super().connection_lost(exc)


async def _open(host: str, port: int, ledger: InFlight | None) -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
    """``asyncio.open_connection``; on virtual time with the counting protocol."""
    if ledger is None:
        return await asyncio.open_connection(host, port)
    loop = asyncio.get_running_loop()
    reader = asyncio.StreamReader(limit=_LIMIT, loop=loop)
    protocol = _CountingProtocol(reader, ledger)
    transport, _ = await loop.create_connection(lambda: protocol, host, port)
    return reader, asyncio.StreamWriter(transport, protocol, reader, loop)


class TcpTransport(Transport):
    """A connected TCP stream. Make one with ``await TcpTransport.connect(host, port)`` (client) or wrap
    the (reader, writer) a server callback gets.

    On a ``arcos.virtual.VirtualTimeLoop`` it reports to the loop's ledger the bytes it writes, the bytes it
    receives and its close, so that virtual time waits for them: a connection it made counts bytes as the
    socket delivers them (``_CountingProtocol``); a wrapped server stream counts them as ``read`` returns them,
    so such a server must keep reading."""

    kind = "tcp"

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, *,
                 write_timeout: float = DEFAULT_WRITE_TIMEOUT) -> None:
        self._reader = reader
        self._writer = writer
        self.write_timeout = write_timeout
        self._closed = False
        self._ledger = in_flight_ledger()
        self._ends = (writer.get_extra_info("sockname"), writer.get_extra_info("peername"))
        self._count_reads = self._ledger is not None and not isinstance(writer.transport.get_protocol(),
                                                                        _CountingProtocol)

    @classmethod
    async def connect(cls, host: str, port: int, *, timeout: float = 5.0,
                      write_timeout: float = DEFAULT_WRITE_TIMEOUT) -> TcpTransport:
        """Open a connection; ConnectError("unresolved") for a host name that does not resolve, ("refused") /
        ("timeout") when the connection cannot be made."""
        ledger = in_flight_ledger()
        if ledger is not None:
            ledger.connecting += 1
        try:
            async with asyncio.timeout(timeout):
                reader, writer = await _open(host, port, ledger)
        except TimeoutError:
            raise ConnectError("timeout", f"TCP connect to {host}:{port} took over {timeout:.1f} s") from None
        except ConnectionRefusedError as e:
            raise ConnectError("refused", f"{host}:{port}: {e.strerror or e}") from None
        except socket.gaierror as e:
            raise ConnectError("unresolved", f"cannot resolve host {host!r}: {e.strerror or e}") from None
        except OSError as e:
            raise ConnectError("refused", f"{host}:{port}: {e}") from None
        finally:
            if ledger is not None:
                ledger.connecting -= 1
        sock = writer.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return cls(reader, writer, write_timeout=write_timeout)

    @property
    def peername(self) -> object:
        return self._writer.get_extra_info("peername")

    async def write(self, data: bytes) -> None:
        if self._closed or self._writer.is_closing():
            raise ConnectionResetError("TCP transport is closed")
        self._writer.write(data)
        if self._ledger is not None:
            self._ledger.sent(*self._ends, len(data))
        if self._writer.transport.get_write_buffer_size() > _HIGH_WATER:
            async with asyncio.timeout(self.write_timeout):
                await self._writer.drain()

    async def drain(self) -> None:
        async with asyncio.timeout(self.write_timeout):
            await self._writer.drain()

    async def read(self, timeout: float | None = None) -> bytes:
        try:
            if timeout is None:
                data = await self._reader.read(_CHUNK)
            else:
                async with asyncio.timeout(timeout):
                    data = await self._reader.read(_CHUNK)
        except (ConnectionResetError, BrokenPipeError):
            data = b""
        if self._ledger is not None and self._count_reads:
            if data:
                self._ledger.received(*self._ends, len(data))
            else:
                self._ledger.closed(*self._ends)
        return data

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._writer.close()
            if self._ledger is not None:
                self._ledger.closed(*self._ends)

    async def wait_closed(self) -> None:
        self.close()
        try:
            async with asyncio.timeout(1.0):
                await self._writer.wait_closed()
        except (TimeoutError, OSError):
            pass

    @property
    def closed(self) -> bool:
        return self._closed
