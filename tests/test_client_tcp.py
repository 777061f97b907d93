"""RobotClient over real TCP on 127.0.0.1 with ephemeral ports."""

from __future__ import annotations

import asyncio
import socket

import pytest

from arcos import ConnectError, connect_tcp
from arcos.constants import Command
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)
from tests.simple_robot import SimpleRobot, SimpleRobotServer


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def test_connect_drive_disconnect():
    robot = SimpleRobot()
    async with SimpleRobotServer(robot) as srv:
        async with connect_tcp("127.0.0.1", srv.port, timeout=5.0) as client:
            assert client.identity is not None and client.identity.subtype == "p3dx"
            await client.enable_motors()
            await client.drive(0.4, 0.0)
            for _ in range(5):
                st = await client.wait_sip(1.0)
            assert st.x > 0.1 and st.motors_enabled
        names = [(c.name, c.value) for _, c in robot.received]
        assert names[-2:] == [("ENABLE", 0), ("CLOSE", 1)]
        # the robot port takes the next client after CLOSE
        async with connect_tcp("127.0.0.1", srv.port, timeout=5.0) as again:
            assert again.state.pose == (0.0, 0.0, 0.0)
        assert robot.sessions == 2


async def test_keepalive_and_lost_over_tcp():
    robot = SimpleRobot()
    async with SimpleRobotServer(robot) as srv, connect_tcp("127.0.0.1", srv.port, lost_after=0.4) as client:
        n0 = len(robot.commands(Command.PULSE))
        await asyncio.sleep(1.1)
        assert len(robot.commands(Command.PULSE)) >= n0 + 2
        robot.sending_sips = False
        err = await asyncio.wait_for(client.wait_lost(), 3.0)
        assert "no SIP" in str(err)


async def test_server_close_is_reported_as_lost():
    robot = SimpleRobot()
    srv = SimpleRobotServer(robot)
    await srv.start()
    try:
        client = await connect_tcp("127.0.0.1", srv.port)
        await srv.close()
        await asyncio.wait_for(client.wait_lost(), 3.0)
        await client.close()
    finally:
        await srv.close()


async def test_refused():
    with pytest.raises(ConnectError) as ei:
        await connect_tcp("127.0.0.1", free_port(), timeout=2.0)
    assert ei.value.reason == "refused"


async def test_silent_server_times_out():
    async def silent(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            await reader.read()
        finally:
            writer.close()

    server = await asyncio.start_server(silent, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    try:
        with pytest.raises(ConnectError) as ei:
            await connect_tcp("127.0.0.1", port, timeout=0.5)
        assert ei.value.reason == "timeout"
    finally:
        server.close()
        await server.wait_closed()
