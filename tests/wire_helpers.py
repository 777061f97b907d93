"""A raw ARCOS client over TCP for the bad-input and fault tests: sends any bytes, records the robot's packets."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable

from arcos.commands import CommandPacket
from arcos.constants import Command, PacketType
from arcos.framing import Framer

__all__ = ["Wire", "open_wire"]


class Wire:
    """A raw TCP client against one robot port that records the robot's packets."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer
        self.framer = Framer()
        self.types: list[int] = []
        self.bytes_in = 0
        self.eof = asyncio.Event()
        self.task = asyncio.create_task(self._read(), name="wire-reader")

    async def _read(self) -> None:
        try:
            while data := await self.reader.read(4096):
                self.bytes_in += len(data)
                self.types += [b[0] for b in self.framer.feed(data)]
        except (ConnectionError, OSError):
            pass
        finally:
            self.eof.set()

    async def send(self, data: bytes, *, sleep: float = 0.0) -> None:
        self.writer.write(data)
        await asyncio.wait_for(self.writer.drain(), 5.0)
        if sleep:
            await asyncio.sleep(sleep)

    async def until(self, cond: Callable[[], bool], what: str, timeout: float = 5.0) -> None:
        try:
            async with asyncio.timeout(timeout):
                while not cond():
                    await asyncio.sleep(0.002)
        except TimeoutError:
            raise AssertionError(f"timed out waiting for {what}") from None

    def sips(self) -> int:
        return sum(1 for t in self.types if t in (PacketType.SIP_STOPPED, PacketType.SIP_MOVING))

    async def handshake(self) -> None:
        for k in range(3):
            n = self.types.count(k)
            await self.send(CommandPacket(k).encode())
            await self.until(lambda k=k, n=n: self.types.count(k) > n, f"SYNC{k} reply")  # type: ignore[misc]
        await self.send(CommandPacket.build(Command.OPEN, 1).encode() + CommandPacket.build(Command.ENABLE, 1).encode())
        await self.until(lambda: self.sips() > 0, "first SIP")

    async def close(self) -> None:
        self.writer.close()
        with contextlib.suppress(Exception):
            await asyncio.wait_for(self.writer.wait_closed(), 2.0)
        self.task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await self.task


async def open_wire(port: int) -> Wire:
    r, w = await asyncio.wait_for(asyncio.open_connection("127.0.0.1", port), 5.0)
    return Wire(r, w)
