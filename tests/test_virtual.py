"""Virtual time that jumps (``arcos.virtual``): the clock moves only when the loop is idle and no byte is on its
way, over real loopback TCP sockets."""

from __future__ import annotations

import asyncio

from arcos.transport.tcp import TcpTransport
from arcos.virtual import InFlight, VirtualClock, VirtualTimeLoop, in_flight_ledger, run_virtual


def _loop() -> VirtualTimeLoop:
    loop = asyncio.get_running_loop()
    assert isinstance(loop, VirtualTimeLoop)
    return loop


def test_time_jumps_to_each_deadline_in_order() -> None:
    woke: list[tuple[str, float]] = []

    async def sleeper(name: str, clock: VirtualClock, dts: list[float]) -> None:
        for dt in dts:
            await clock.sleep(dt)
            woke.append((name, clock.now()))

    async def main() -> tuple[float, int]:
        clock = _loop().clock
        await asyncio.gather(sleeper("a", clock, [1.0, 1.0, 1.0]), sleeper("b", clock, [1.5, 100.0]),
                             sleeper("c", clock, [3.0]))
        return clock.now(), clock.jumps

    now, jumps = run_virtual(main())
    assert woke == [("a", 1.0), ("b", 1.5), ("a", 2.0), ("c", 3.0), ("a", 3.0), ("b", 101.5)]  # ties: who slept first
    assert now == 101.5
    assert jumps == 5  # 1.0, 1.5, 2.0, 3.0 (a and c together), 101.5


def test_a_cancelled_sleeper_does_not_hold_time() -> None:
    async def main() -> float:
        clock = _loop().clock
        t = asyncio.create_task(clock.sleep(50.0))
        await asyncio.sleep(0)
        t.cancel()
        await clock.sleep(2.0)
        return clock.now()

    assert run_virtual(main()) == 2.0


def test_bytes_arrive_before_time_moves() -> None:
    """A client writes, then sleeps on the clock; the server must see every message at the instant it was sent
    (time may not jump while the bytes cross the socket), and the echo must be back before the next one."""
    seen: list[tuple[bytes, float]] = []

    async def main() -> tuple[list[float], int]:
        loop = _loop()
        clock = loop.clock
        finished = asyncio.Event()

        async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            tr = TcpTransport(reader, writer)
            while data := await tr.read():
                seen.append((data, clock.now()))
                await tr.write(data)
            await tr.wait_closed()
            finished.set()

        server = await asyncio.start_server(serve, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        client = await TcpTransport.connect("127.0.0.1", port)
        echoed_at: list[float] = []
        for i in range(50):
            await client.write(b"m%03d" % i)
            await clock.sleep(0.04)
            echoed_at.append(clock.now())
            assert await asyncio.wait_for(client.read(), 5.0) == b"m%03d" % i
        await client.wait_closed()
        await finished.wait()
        server.close()
        await server.wait_closed()
        return echoed_at, loop.in_flight.total

    echoed_at, left = run_virtual(main())
    assert [d for d, _ in seen] == [b"m%03d" % i for i in range(50)]
    assert all(abs(t - 0.04 * i) < 1e-9 for i, (_, t) in enumerate(seen))
    assert all(abs(t - 0.04 * (i + 1)) < 1e-9 for i, t in enumerate(echoed_at))
    assert left == 0


def test_in_flight_ledger_counts_per_direction_and_writes_off_on_close() -> None:
    led = InFlight()
    a, b = ("127.0.0.1", 5000), ("127.0.0.1", 8101)
    led.sent(a, b, 10)
    led.sent(b, a, 4)
    assert led.total == 14 and led.busy
    led.received(b, a, 6)  # b read 6 of a's 10
    assert led.total == 8
    led.closed(b, a)  # b reads no more: a's last 4 are written off, b's 4 to a still count
    assert led.total == 4
    led.sent(a, b, 3)  # towards a closed end: not counted
    assert led.total == 4
    led.received(a, b, 4)
    assert led.total == 0 and not led.busy


def test_a_peer_that_closes_with_bytes_unread_does_not_stop_time() -> None:
    async def main() -> float:
        clock = _loop().clock
        closed = asyncio.Event()

        async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            tr = TcpTransport(reader, writer)
            await asyncio.sleep(0.05)  # the client's bytes arrive in the stream's buffer meanwhile
            await tr.wait_closed()  # and are never read
            closed.set()

        server = await asyncio.start_server(serve, "127.0.0.1", 0)
        client = await TcpTransport.connect("127.0.0.1", server.sockets[0].getsockname()[1])
        await client.write(b"unread")
        await closed.wait()
        await clock.sleep(5.0)
        await client.wait_closed()
        server.close()
        await server.wait_closed()
        return clock.now()

    assert run_virtual(main()) == 5.0


def test_no_ledger_outside_a_virtual_loop() -> None:
    assert in_flight_ledger() is None
    assert asyncio.run(_ledger_here()) is None
    assert isinstance(run_virtual(_ledger_here()), InFlight)


async def _ledger_here() -> InFlight | None:
    return in_flight_ledger()
