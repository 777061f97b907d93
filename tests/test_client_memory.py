"""RobotClient against SimpleRobot over the in-memory transport pair."""

from __future__ import annotations

import asyncio
import itertools
import math

import pytest

from arcos import ConnectError, ConnectionLost, ManualClock, RobotClient, ScaledClock
from arcos.codec import encode_robot_packet
from arcos.commands import CommandPacket
from arcos.constants import Command
from arcos.framing import encode_frame
from arcos.packets import SyncReply
from arcos.params import P3DX
from arcos.sync import ClientSyncConfig
from arcos.transport import memory_pair
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)
from tests.simple_robot import SimpleRobot


async def start(robot: SimpleRobot | None = None, **kw):
    robot = robot or SimpleRobot()
    ct, rt = memory_pair()
    serve = asyncio.create_task(robot.serve(rt))
    client = RobotClient(ct, clock=robot.clock, **kw)
    await client.connect(timeout=5.0)
    return robot, client, serve


async def finish(client: RobotClient, serve: asyncio.Task[None]) -> None:
    await client.close()
    await asyncio.wait_for(serve, 2.0)


async def test_connect_identity_config_state():
    robot, client, serve = await start()
    try:
        assert client.identity is not None
        assert (client.identity.name, client.identity.robot_class, client.identity.subtype) == \
            ("dcf2-simple", "Pioneer", "p3dx")
        assert client.params is P3DX
        assert client.config is not None and client.config.serial_number == "SIM"
        assert client.config_values["trans_vel_top"] > 0
        st = client.state
        assert st.sip_count >= 1 and st.pose == (0.0, 0.0, 0.0)
        assert st.motors_enabled is False and st.sonar_enabled is True
        assert len(st.sonar) == 16
        assert all(e is not None and e.range == 5.0 and e.is_max_range for e in st.sonar)
        e3 = st.sonar[3]
        assert e3 is not None
        assert e3.robot_x == pytest.approx(0.166 + 5.0 * math.cos(math.radians(10)))
        assert e3.odom_y == pytest.approx(e3.robot_y)
        assert st.battery == pytest.approx(13.0)
        sent = [c.command for _, c in robot.received]
        assert sent[:5] == [0, 1, 2, Command.OPEN, Command.CONFIG]
    finally:
        await finish(client, serve)


async def test_drive_changes_odometry_and_rate():
    _robot, client, serve = await start()
    try:
        await client.enable_motors()
        await client.drive(0.5, 0.0)
        for _ in range(6):
            st = await client.wait_sip(1.0)
        assert st.motors_enabled
        assert st.x > 0.15 and abs(st.y) < 1e-3
        assert st.v == pytest.approx(0.5, abs=1e-3)
        assert 5.0 < st.sip_rate < 20.0
        await client.drive(0.0, 0.0)
        await client.reset_odometry()
        for _ in range(3):
            st = await client.wait_sip(1.0)
        assert st.pose == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)
        await client.set_rot_vel(math.radians(30))
        await client.set_vel(0.0)
        for _ in range(3):
            st = await client.wait_sip(1.0)
        assert st.w == pytest.approx(math.radians(30), abs=0.01)
        assert st.th > 0.0
    finally:
        await finish(client, serve)


async def test_command_encodings():
    robot, client, serve = await start()
    try:
        await client.set_vel(0.2)
        await client.set_rot_vel(math.radians(-15))
        await client.set_vel2(0.2, -0.2)
        await client.set_heading(math.radians(90))
        await client.set_delta_heading(math.radians(-45))
        await client.move(-0.25)
        await client.set_trans_accel(0.3)
        await client.set_trans_decel(0.3)
        await client.set_rot_accel(math.radians(100))
        await client.set_rot_decel(math.radians(100))
        await client.set_max_vel(1.5)
        await client.set_max_rot_vel(math.radians(150))
        await client.sonar_off()
        await client.sim_message("Hello")
        await client.stop()
        await client.estop()
        await client.send(CommandPacket.build(Command.BUMPSTALL, 3))
        truth_task = asyncio.create_task(client.request_sim_truth(1.0))
        await client.sim_set_pose(1.0, -0.5, math.radians(90))
        truth = await truth_task
        assert truth is client.sim_truth
        await asyncio.sleep(0.05)
        frames = [c.encode().hex(" ") for _, c in robot.received]
        for golden in ("fa fb 06 0b 3b c8 00 d3 3b", "fa fb 06 15 1b 0f 00 24 1b", "fa fb 06 20 3b f6 0a 16 45",
                       "fa fb 06 0c 3b 5a 00 66 3b", "fa fb 06 05 1b 2c 01 31 1c",
                       "fa fb 0b ee 2b 05 48 65 6c 6c 6f 00 c5 4e",
                       "fa fb 10 e0 3b e8 03 00 00 0c fe ff ff 5a 00 00 00 2f 3b"):
            assert golden in frames
        values = {c.name: c.value for _, c in robot.received}
        assert values["DHEAD"] == -45 and values["MOVE"] == -250 and values["SETV"] == 1500
        assert values["SETRV"] == 150 and values["SONAR"] == 0 and values["BUMPSTALL"] == 3
        assert robot.commands(Command.SETRA)[-1].value == -100
        t2 = await client.request_sim_truth(1.0)
        assert (t2.x, t2.y) == pytest.approx((1.0, -0.5)) and t2.th == pytest.approx(math.pi / 2)
    finally:
        await finish(client, serve)


async def test_keepalive_pulses_when_idle():
    robot, client, serve = await start()
    try:
        n0 = len(robot.commands(Command.PULSE))
        await asyncio.sleep(1.25)
        pulses = [t for t, c in robot.received if c.command == Command.PULSE][n0:]
        assert len(pulses) >= 2
        assert all(b - a > 0.3 for a, b in itertools.pairwise(pulses))
        # while commands flow, no PULSE is needed
        n1 = len(robot.commands(Command.PULSE))
        for _ in range(8):
            await client.set_vel(0.0)
            await asyncio.sleep(0.1)
        assert len(robot.commands(Command.PULSE)) == n1
    finally:
        await finish(client, serve)


async def test_lost_when_sips_stop():
    lost: list[ConnectionLost] = []
    robot, client, serve = await start(lost_after=0.3, on_lost=lost.append)
    try:
        robot.sending_sips = False
        waiter = asyncio.create_task(client.wait_sip())
        err = await asyncio.wait_for(client.wait_lost(), 3.0)
        assert "no SIP" in str(err) and lost == [err] and client.is_lost
        with pytest.raises(ConnectionLost):
            await waiter
        with pytest.raises(ConnectionLost):
            await client.set_vel(0.1)
        with pytest.raises(ConnectionLost):
            _ = client.state
        await asyncio.sleep(0.05)
        names = [c.name for _, c in robot.received]
        assert "STOP" in names[-3:] and robot.commands(Command.VEL)[-1].value == 0
    finally:
        await finish(client, serve)


async def test_lost_on_eof():
    robot = SimpleRobot()
    ct, rt = memory_pair()
    serve = asyncio.create_task(robot.serve(rt))
    client = RobotClient(ct)
    await client.connect(timeout=5.0)
    rt.close()
    err = await asyncio.wait_for(client.wait_lost(), 2.0)
    assert "closed" in str(err)
    await finish(client, serve)


async def test_disconnect_sends_enable0_then_close():
    robot, client, serve = await start()
    await client.enable_motors()
    await finish(client, serve)
    names = [(c.name, c.value) for _, c in robot.received]
    assert names[-2:] == [("ENABLE", 0), ("CLOSE", 1)]
    assert client.transport.closed


async def test_undecodable_packets_are_counted_not_fatal():
    _robot, client, serve = await start()
    try:
        rt = client.transport.peer  # type: ignore[attr-defined]
        await rt.write(b"junk\xfa\x00" + encode_frame(bytes((0x32, 1, 2))) + b"\xfa\xfb\x06\x20\x00\x00\x00\x00\x00")
        await rt.write(encode_frame(encode_robot_packet(SyncReply(0))))
        await client.wait_sip(1.0)
        st = await client.wait_sip(1.0)
        assert st.stats.undecodable >= 1 and st.stats.garbage_bytes > 0
        assert client.is_connected
    finally:
        await finish(client, serve)


class _Mute:
    """A robot side that never answers (or answers with junk frames)."""

    def __init__(self, reply: bytes = b"") -> None:
        self.reply = reply

    async def serve(self, tr) -> None:
        while True:
            data = await tr.read()
            if not data:
                return
            if self.reply:
                await tr.write(self.reply)


@pytest.mark.parametrize(("reply", "reason"), [(b"", "no sync reply"),
                                                 (encode_frame(bytes((0x20, 0))), "bad replies")])
async def test_connect_failures(reply: bytes, reason: str):
    ct, rt = memory_pair()
    serve = asyncio.create_task(_Mute(reply).serve(rt))
    client = RobotClient(ct, sync_config=ClientSyncConfig(reply_timeout=0.05, max_misses=2, max_attempts=4))
    with pytest.raises(ConnectError) as ei:
        await client.connect(timeout=5.0)
    assert ei.value.reason == reason
    assert ct.closed
    await asyncio.wait_for(serve, 1.0)


async def test_connect_timeout():
    ct, rt = memory_pair()
    serve = asyncio.create_task(_Mute().serve(rt))
    client = RobotClient(ct)
    with pytest.raises(ConnectError) as ei:
        await client.connect(timeout=0.3)
    assert ei.value.reason == "timeout"
    await asyncio.wait_for(serve, 1.0)


async def test_scaled_clock_runs_everything_faster():
    clock = ScaledClock(5.0)
    robot, client, serve = await start(SimpleRobot(clock=clock), lost_after=5.0)
    try:
        await client.enable_motors()
        await client.drive(0.5, 0.0)
        await asyncio.sleep(0.4)  # 2 s of simulated time
        st = client.state
        assert 0.4 < st.x < 1.6
        assert 5.0 < st.sip_rate < 20.0  # measured on the simulated clock: 10 Hz (50 Hz of wall time)
        robot.sending_sips = False
        t0 = asyncio.get_running_loop().time()
        await asyncio.wait_for(client.wait_lost(), 3.0)  # 5 s simulated = 1 s wall
        assert asyncio.get_running_loop().time() - t0 < 2.5
    finally:
        await finish(client, serve)


async def test_manual_clock_handshake_and_keepalive():
    clock = ManualClock()
    robot = SimpleRobot(clock=clock)
    ct, rt = memory_pair()
    serve = asyncio.create_task(robot.serve(rt))
    client = RobotClient(ct, clock=clock, lost_after=1.0)
    conn = asyncio.create_task(client.connect(timeout=5.0))
    for _ in range(40):
        if conn.done():
            break
        await clock.advance(0.05)
    await conn
    n0 = len(robot.commands(Command.PULSE))
    robot.sending_sips = False
    await clock.advance(0.55)
    assert len(robot.commands(Command.PULSE)) == n0 + 1
    await clock.advance(0.6)
    assert client.is_lost
    await finish(client, serve)
