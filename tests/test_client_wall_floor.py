"""Network waits on a scaled clock (arcos.clock.wall_timeout): a robot whose replies take longer in wall time than
the client's scaled timeouts still connects, because the handshake's reply waits, the CONFIG wait and the first
SIP's wait are never shorter in wall time than min(nominal, wall_floor). With ``wall_floor=0`` the same robot
cannot be reached: the floor is what makes the difference."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator

import pytest

from arcos import ConnectError, ManualClock, RobotClient, ScaledClock, WallClock
from arcos.client import connect_tcp
from arcos.clock import WALL_FLOOR, wall_floor_extra, wall_timeout
from arcos.transport import memory_pair
from arcos.transport.base import Transport
from tests.simple_robot import SimpleRobot, SimpleRobotServer

SPEED = 50.0  # the client's 1 s reply wait is 20 ms of wall time, its 2 s first-SIP wait 40 ms
DELAY = 0.2  # wall seconds every robot write takes to arrive


class SlowLink(Transport):
    """The robot's end of a link on which every write arrives ``delay`` wall seconds late (in order)."""

    kind = "memory"

    def __init__(self, inner: Transport, delay: float) -> None:
        self.inner = inner
        self.delay = delay
        self._lock = asyncio.Lock()

    async def write(self, data: bytes) -> None:
        async with self._lock:
            await asyncio.sleep(self.delay)
            with contextlib.suppress(ConnectionError):
                await self.inner.write(data)

    async def read(self, timeout: float | None = None) -> bytes:
        return await self.inner.read(timeout)

    def close(self) -> None:
        self.inner.close()

    @property
    def closed(self) -> bool:
        return self.inner.closed


@contextlib.asynccontextmanager
async def slow_robot() -> AsyncIterator[Transport]:
    ct, rt = memory_pair()
    serve = asyncio.create_task(SimpleRobot(clock=WallClock()).serve(SlowLink(rt, DELAY)), name="slow-robot")
    try:
        yield ct
    finally:
        rt.close()
        serve.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await serve


def test_wall_timeout_rule() -> None:
    assert wall_timeout(WallClock(), 2.0) == 2.0  # speed 1: unchanged
    assert wall_timeout(ScaledClock(10.0), 2.0) == 2.0  # speed 10: 0.2 s would be too short
    assert wall_timeout(ScaledClock(10.0), 30.0) == pytest.approx(WALL_FLOOR)  # capped at the floor ...
    assert wall_timeout(ScaledClock(2.0), 30.0) == pytest.approx(15.0)  # ... unless scaling leaves more
    assert wall_timeout(ScaledClock(10.0), 2.0, floor=0.0) == pytest.approx(0.2)
    assert wall_floor_extra(ManualClock(), 1.0) == 0.0  # a manual clock's waits never sleep in real time
    assert wall_floor_extra(ScaledClock(10.0), 1.0) == pytest.approx(0.9)


async def test_slow_robot_connects_on_a_fast_clock_thanks_to_the_wall_floor() -> None:
    async with slow_robot() as ct:
        client = RobotClient(ct, clock=ScaledClock(SPEED), lost_after=1e6)
        await client.connect(timeout=10.0)  # 10 clock s = 0.2 wall s, floored to 10 wall s
        try:
            assert client.identity is not None and client.identity.name == "dcf2-simple"
            assert client.config is not None  # the CONFIG wait was floored too
            assert client.last_state is not None  # and the first SIP's
        finally:
            await client.close()


async def test_without_the_floor_the_same_robot_cannot_be_reached() -> None:
    async with slow_robot() as ct:
        client = RobotClient(ct, clock=ScaledClock(SPEED), lost_after=1e6, wall_floor=0.0)
        with pytest.raises(ConnectError) as e:
            await client.connect(timeout=10.0)
        assert e.value.reason in ("no sync reply", "bad replies", "timeout")


async def test_connect_tcp_passes_first_sip_timeout_and_wall_floor() -> None:
    async with SimpleRobotServer(SimpleRobot()) as srv, \
            connect_tcp("127.0.0.1", srv.port, first_sip_timeout=3.5, wall_floor=4.0) as c:
        assert c.first_sip_timeout == 3.5 and c.wall_floor == 4.0
        assert c.last_state is not None
