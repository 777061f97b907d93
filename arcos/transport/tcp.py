"""TCP transport over asyncio streams; every await has a timeout."""

from __future__ import annotations

import asyncio
import socket

from arcos.errors import ConnectError
from arcos.transport.base import DEFAULT_WRITE_TIMEOUT, Transport

__all__ = ["TcpTransport"]

_HIGH_WATER = 64 * 1024  # drain only when this much is queued in the socket's write buffer
_CHUNK = 65536


class TcpTransport(Transport):
    """A connected TCP stream. Make one with ``await TcpTransport.connect(host, port)`` (client) or wrap
    the (reader, writer) a server callback gets."""

    kind = "tcp"

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, *,
                 write_timeout: float = DEFAULT_WRITE_TIMEOUT) -> None:
        self._reader = reader
        self._writer = writer
        self.write_timeout = write_timeout
        self._closed = False

    @classmethod
    async def connect(cls, host: str, port: int, *, timeout: float = 5.0,
                      write_timeout: float = DEFAULT_WRITE_TIMEOUT) -> TcpTransport:
        """Open a connection; ConnectError("unresolved") for a host name that does not resolve, ("refused") /
        ("timeout") when the connection cannot be made."""
        try:
            async with asyncio.timeout(timeout):
                reader, writer = await asyncio.open_connection(host, port)
        except TimeoutError:
            raise ConnectError("timeout", f"TCP connect to {host}:{port} took over {timeout:.1f} s") from None
        except ConnectionRefusedError as e:
            raise ConnectError("refused", f"{host}:{port}: {e.strerror or e}") from None
        except socket.gaierror as e:
            raise ConnectError("unresolved", f"cannot resolve host {host!r}: {e.strerror or e}") from None
        except OSError as e:
            raise ConnectError("refused", f"{host}:{port}: {e}") from None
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
        if self._writer.transport.get_write_buffer_size() > _HIGH_WATER:
            async with asyncio.timeout(self.write_timeout):
                await self._writer.drain()

    async def drain(self) -> None:
        async with asyncio.timeout(self.write_timeout):
            await self._writer.drain()

    async def read(self, timeout: float | None = None) -> bytes:
        try:
            if timeout is None:
                return await self._reader.read(_CHUNK)
            async with asyncio.timeout(timeout):
                return await self._reader.read(_CHUNK)
        except (ConnectionResetError, BrokenPipeError):
            return b""

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._writer.close()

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
