"""RobotClient over a real pseudo-terminal pair: pyserial on the slave, SimpleRobot on the master."""

from __future__ import annotations

import asyncio
import contextlib
import os

import pytest

from arcos import connect_serial
from arcos.constants import Command
from arcos.transport.serial import PtyRobotEnd
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)
from tests.simple_robot import SimpleRobot


@contextlib.asynccontextmanager
async def pty_robot(robot: SimpleRobot):
    master, slave = os.openpty()
    end = PtyRobotEnd(master, slave, baud=9600)
    serve = asyncio.create_task(robot.serve(end))
    try:
        yield os.ttyname(slave), end
    finally:
        end.close()
        with contextlib.suppress(Exception):
            await asyncio.wait_for(serve, 2.0)
        os.close(master)
        os.close(slave)


async def test_serial_hostbaud_switch():
    robot = SimpleRobot(reset_baud=2)
    async with pty_robot(robot) as (device, end):
        async with connect_serial(device, 9600, switch_to_baud=38400, timeout=10.0) as client:
            assert client.transport.kind == "serial"
            assert client.identity is not None and client.identity.name == "dcf2-simple"
            assert client.baud_switched_to == 38400 and end.baud == 38400
            assert client.transport.baud == 38400  # type: ignore[attr-defined]
            await client.enable_motors()
            await client.drive(0.3, 0.0)
            for _ in range(4):
                st = await client.wait_sip(1.0)
            assert st.x > 0.05
            thread = client.transport._thread  # type: ignore[attr-defined]
        assert not thread.is_alive()
        assert robot.commands(Command.HOSTBAUD)[0].value == 2
        # The client has written and drained CLOSE; the robot end reads the pty on its own schedule.
        for _ in range(200):
            if robot.commands(Command.CLOSE):
                break
            await asyncio.sleep(0.01)
        names = [c.name for _, c in robot.received]
        assert names[-2:] == ["ENABLE", "CLOSE"]


async def test_serial_without_autobaud_stays_at_9600():
    robot = SimpleRobot(reset_baud=0)
    async with pty_robot(robot) as (device, end), connect_serial(device, 9600, timeout=10.0) as client:
        assert client.baud_switched_to is None and end.baud == 9600
        assert not robot.commands(Command.HOSTBAUD)
        await client.wait_sip(1.0)


async def test_serial_hostbaud_fallback_when_robot_does_not_switch():
    class Stubborn(SimpleRobot):
        async def _command(self, cmd, tr):  # ignores HOSTBAUD
            if cmd.command != Command.HOSTBAUD:
                await super()._command(cmd, tr)

    robot = Stubborn(reset_baud=2)
    async with pty_robot(robot) as (device, _end), connect_serial(device, 9600, timeout=10.0) as client:
        assert client.baud_switched_to is None
        assert client.transport.baud == 9600  # type: ignore[attr-defined]
        st = await client.wait_sip(1.0)
        assert st.sip_count > 1


async def test_serial_open_failure():
    from arcos import ConnectError

    with pytest.raises(ConnectError) as ei:
        await connect_serial("/dev/does-not-exist-arcos", 9600)
    assert ei.value.reason == "refused"
