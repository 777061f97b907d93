"""The emulator server over real TCP on 127.0.0.1: handshake, SIPs, motion, sonar, watchdog,
contacts, simulator commands, bad input, connection life cycle.

Times are counted in simulated seconds of the server's world (``speed`` > 1 keeps the tests quick); a client
that uses the server's clock keeps its keep-alive and timeouts on the same time line.
"""

from __future__ import annotations

import asyncio
import math
import socket
from pathlib import Path

import numpy as np
import pytest

from arcos.client import RobotClient, StateSnapshot, connect_tcp
from arcos.commands import CommandPacket
from arcos.constants import Command, PacketType
from arcos.framing import encode_frame
from arcos.packets import ConfigPacket, SimStat, Sip
from arcos.params import P3DX
from emulator.geometry import Box, Circle, Segment
from emulator.mapfile import load_map
from emulator.movers import Mover
from emulator.server import EmulatorServer, ServerConfig
from emulator.session import EMULATOR_NAME
from emulator.world import RobotSpec, World
from tests.emulator_helpers import TIMEOUT, RawClient, running, sim_wait, until
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)

SPEED = 10.0
SIM_TIMEOUT = TIMEOUT * SPEED  # wait_sip/request_sim_truth timeouts are simulated seconds: TIMEOUT of wall time




def world_with(*obstacles: tuple[str, Box | Circle | Segment], start: tuple[float, float, float] = (0, 0, 0),
               movers: tuple[Mover, ...] = ()) -> World:
    return World([RobotSpec("r1", P3DX, start)], np.random.default_rng(0), obstacles=obstacles, movers=movers)


def client(srv: EmulatorServer, k: int = 0, **kw: object):  # type: ignore[no-untyped-def]
    """connect_tcp to robot k on the server's clock (keep-alive and timeouts in simulated time; the connect's
    network waits are never shorter in wall time than their nominal length, see arcos.clock.wall_timeout)."""
    kw.setdefault("lost_after", 8.0 * SPEED)  # ARIA's 8 s, in wall seconds even when the machine is loaded
    return connect_tcp("127.0.0.1", srv.endpoints[k].port, clock=srv.clock,
                       **kw)  # type: ignore[arg-type]


async def drive_for(world: World, c: RobotClient, v: float, dt: float) -> None:
    await c.enable_motors()
    await c.set_vel(v)
    await sim_wait(world, dt)


# --- handshake, identity, SIP rate -------------------------------------------------------------------------------


async def test_handshake_identity_and_config() -> None:
    async with running(World.empty(2), speed=SPEED) as srv, client(srv) as c:
        assert c.identity is not None
        assert (c.identity.name, c.identity.robot_class, c.identity.subtype) == (EMULATOR_NAME, "Pioneer", "p3dx")
        cfg = c.config
        assert cfg is not None
        assert cfg.serial_number == "SIM"
        assert cfg.name == EMULATOR_NAME
        assert cfg.sip_cycle == 100 and cfg.watchdog == 2000
        # real velocities and accelerations, or ARIA clamps every VEL to 0 (docs/emulator.md, "Connections")
        assert cfg.trans_vel_top > 0 and cfg.rot_vel_top > 0 and cfg.trans_accel_top > 0
        assert (cfg.trans_vel_max, cfg.rot_vel_max) == (3000, 150)
        assert (cfg.trans_accel, cfg.trans_decel, cfg.rot_accel, cfg.rot_decel) == (300, 300, 100, 100)
        st = await c.wait_sip(SIM_TIMEOUT)
        assert not st.motors_enabled and st.sonar_enabled
        assert st.raw is not None and st.raw.ptype == PacketType.SIP_STOPPED and len(st.raw.sonar) == 16


async def test_config_reflects_set_commands() -> None:
    async with running(World.empty(1), speed=SPEED) as srv, client(srv) as c:
        await c.set_max_vel(0.5)
        await c.set_trans_decel(0.6)
        await c.set_max_rot_vel(math.radians(90))
        raw = await config_after(c)
        assert (raw.trans_vel_max, raw.trans_decel, raw.rot_vel_max, raw.trans_accel) == (500, 600, 90, 300)


async def config_after(c: RobotClient) -> ConfigPacket:
    """Send CONFIG 1 and return the CONFIG packet that answers it."""
    got: list[object] = []
    c.on_packet(got.append)
    await c.send(CommandPacket.build(Command.CONFIG, 1))
    await until(lambda: any(isinstance(p, ConfigPacket) for p in got), what="CONFIG")
    return next(p for p in got if isinstance(p, ConfigPacket))


async def test_sip_rate_over_simulated_time() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv, client(srv) as c:
        await c.wait_sip(SIM_TIMEOUT)
        n0, t0 = c.state.sip_count, world.t
        await sim_wait(world, 5.0)
        await c.wait_sip(SIM_TIMEOUT)
        n, dt = c.state.sip_count - n0, world.t - t0
        assert abs(n - dt / 0.1) <= 2, (n, dt)
        assert srv.ports[0].session.stats.sips_sent >= n


async def test_sip_period_option() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED, sip_ms=50) as srv, client(srv) as c:
        await c.wait_sip(SIM_TIMEOUT)
        n0, t0 = c.state.sip_count, world.t
        await sim_wait(world, 3.0)
        assert abs((c.state.sip_count - n0) - (world.t - t0) / 0.05) <= 3
        assert c.config is not None and c.config.sip_cycle == 50


# --- motion and odometry --------------------------------------------------------------------------------------


async def test_odometry_follows_commanded_velocity() -> None:
    world = World.empty(1)
    async with running(world, speed=5.0) as srv, client(srv) as c:
        await c.enable_motors()
        await c.set_vel(0.3)
        t0 = world.t
        await until(lambda: world.t >= t0 + 2.0)
        st = await c.wait_sip(SIM_TIMEOUT)
        elapsed = world.t - t0
        # 0.3 m/s for `elapsed` s minus the 1 s ramp at 0.3 m/s^2 (which costs 0.15 m): about 0.45 m at 2 s
        expect = 0.3 * elapsed - 0.15
        assert st.x == pytest.approx(expect, abs=0.03)
        assert abs(st.y) < 1e-3 and abs(st.th) < 1e-3
        assert st.v == pytest.approx(0.3, abs=0.005) and st.motors_enabled
        tx, ty, _ = world.pose(0)  # the world may have stepped once or twice since that SIP went out
        assert tx - 0.07 <= st.x <= tx + 1e-3 and abs(ty) < 1e-6


async def test_rotation_and_heading_report() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv, client(srv) as c:
        await c.enable_motors()
        await c.set_heading(math.radians(90))
        await until(lambda: abs(world.pose(0)[2] - math.pi / 2) < 0.01 and world.velocity(0)[1] == 0.0,
                    what="heading 90 deg")
        st = await c.wait_sip(SIM_TIMEOUT)
        st = await c.wait_sip(SIM_TIMEOUT)
        assert st.th == pytest.approx(math.pi / 2, abs=0.01)
        assert st.x == pytest.approx(0.0, abs=1e-3)


async def test_motion_commands_ignored_while_motors_disabled() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv, client(srv) as c:
        await c.set_vel(0.3)  # the motors are disabled after OPEN, as a real robot
        await sim_wait(world, 1.0)
        assert world.pose(0)[0] == 0.0 and not c.state.motors_enabled


# --- sonar -----------------------------------------------------------------------------------------------------


def expected_wall_ranges(wall_x: float, half_len: float) -> list[float]:
    """Ranges of a P3-DX at the origin facing +x to the wall x = wall_x, |y| <= half_len (single ray each)."""
    out = []
    for sp in P3DX.sonar_poses:
        r = P3DX.sonar_max_range
        c = math.cos(sp.th)
        if c > 1e-9:
            t = (wall_x - sp.x) / c
            if 0 < t <= r and abs(sp.y + t * math.sin(sp.th)) <= half_len:
                r = t
        out.append(r)
    return out


async def test_sonar_sees_wall_at_known_distance() -> None:
    world = world_with(("wall", Segment(1.5, -2.0, 1.5, 2.0)))
    async with running(world, speed=SPEED) as srv, client(srv) as c:
        st = await c.wait_sip(SIM_TIMEOUT)
        got = st.sonar_ranges()
        want = expected_wall_ranges(1.5, 2.0)
        assert all(g is not None for g in got)
        for k, (g, w) in enumerate(zip(got, want, strict=True)):
            assert g == pytest.approx(w, abs=0.002), k
        front = P3DX.sonar_poses[3]
        assert got[3] == pytest.approx((1.5 - front.x) / math.cos(front.th), abs=0.002)
        assert got[8] == pytest.approx(P3DX.sonar_max_range)  # the rear ring sees nothing
        assert st.sonar[8] is not None and st.sonar[8].is_max_range


async def test_sonar_sees_box_and_follows_robot() -> None:
    world = world_with(("box", Box(2.0, 0.0, 0.4, 2.0)))
    async with running(world, speed=SPEED) as srv, client(srv) as c:
        st = await c.wait_sip(SIM_TIMEOUT)
        front = P3DX.sonar_poses[3]
        r0 = st.sonar_ranges()[3]
        assert r0 == pytest.approx((1.8 - front.x) / math.cos(front.th), abs=0.002)
        await c.sim_set_pose(0.5, 0.0, 0.0)
        await sim_wait(world, 0.3)
        st = await c.wait_sip(SIM_TIMEOUT)
        assert st.sonar_ranges()[3] == pytest.approx((1.3 - front.x) / math.cos(front.th), abs=0.002)


async def test_sonar_off_sends_no_readings() -> None:
    async with running(World.empty(1), speed=SPEED) as srv, client(srv) as c:
        await c.sonar_off()
        await until(lambda: not c.state.sonar_enabled, what="sonar flags off")
        st = await c.wait_sip(SIM_TIMEOUT)
        assert st.raw is not None and st.raw.sonar == () and st.raw.flags & 0x1E == 0
        await c.sonar_on()
        await until(lambda: c.state.raw is not None and len(c.state.raw.sonar) == 16, what="sonar back")


async def test_map_lines_seen_by_sonar(tmp_path: Path) -> None:
    f = tmp_path / "wall.map"
    f.write_text("2D-Map\nNumLines: 1\nLINES\n1200 -1000 1200 1000\nDATA\n")
    world = World([RobotSpec("r1")], np.random.default_rng(0), map=load_map(f))
    async with running(world, speed=SPEED) as srv, client(srv) as c:
        st = await c.wait_sip(SIM_TIMEOUT)
        want = expected_wall_ranges(1.2, 1.0)
        for k in range(16):
            # the map is rasterized at 20 mm (MobileSim's grid): within one cell of the exact line
            assert st.sonar_ranges()[k] == pytest.approx(want[k], abs=0.025), k
        assert want[3] < 1.2


# --- watchdog --------------------------------------------------------------------------------------------------


async def test_watchdog_stops_silent_client_and_resumes() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv, client(srv, keepalive=1e6) as c:
        await c.enable_motors()
        await c.set_vel(0.3)
        t_last = world.t  # the last packet from the client
        await until(lambda: world.velocity(0)[0] >= 0.3, what="cruise")
        await until(lambda: world.t >= t_last + 1.8)
        assert world.velocity(0)[0] == pytest.approx(0.3)  # still driving before the watchdog time
        await until(lambda: world.velocity(0)[0] < 0.3, what="watchdog stop")
        assert world.t - t_last < 2.0 + 0.3  # the stop begins at the 2 s watchdog (+ a SIP period)
        await until(lambda: world.velocity(0)[0] == 0.0, what="stopped")
        st = await c.wait_sip(SIM_TIMEOUT)
        assert st.v == 0.0
        session = srv.ports[0].session
        assert session.stats.watchdog_stops == 1
        x_stop = world.pose(0)[0]
        await sim_wait(world, 1.0)
        assert world.pose(0)[0] == x_stop  # held
        await c.send(CommandPacket(Command.PULSE))  # any packet: the last command is in force again
        await until(lambda: world.velocity(0)[0] >= 0.3, what="resume")
        assert world.pose(0)[0] > x_stop


async def test_watchdog_warn_only_keeps_moving() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED, watchdog="warn") as srv, client(srv, keepalive=1e6) as c:
        await c.enable_motors()
        await c.set_vel(0.3)
        t_last = world.t
        await until(lambda: world.t >= t_last + 3.5)
        assert world.velocity(0)[0] == pytest.approx(0.3)
        assert srv.ports[0].session.stats.watchdog_stops == 1  # warned once


async def test_keepalive_client_never_trips_watchdog() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv, client(srv) as c:
        await drive_for(world, c, 0.2, 4.0)
        assert world.velocity(0)[0] == pytest.approx(0.2)
        assert srv.ports[0].session.stats.watchdog_stops == 0 and c.pulses_sent > 0


# --- contacts -------------------------------------------------------------------------------------------------


async def test_stall_on_box_contact_counted_once() -> None:
    world = world_with(("box", Box(1.0, 0.0, 0.4, 1.0)))
    async with running(world, speed=SPEED) as srv, client(srv) as c:
        await c.enable_motors()
        await c.set_vel(0.4)
        await until(lambda: c.state.stalled, what="stall bits")
        st = c.state
        assert st.left_stalled and st.right_stalled and st.stall_bumpers == 0x0101
        await sim_wait(world, 1.0)  # keep pushing
        assert c.state.stalled
        touch_x = 1.0 - 0.2 - P3DX.radius
        assert world.pose(0)[0] == pytest.approx(touch_x, abs=0.003)
        assert world.contact_count(0) == 1 and world.in_contact_with(0) == ["box"]
        assert [e.other_name for e in world.contact_events] == ["box"]
        await c.set_vel(-0.2)  # back off: the stall clears
        await until(lambda: not c.state.stalled and world.pose(0)[0] < touch_x - 0.05, what="released")
        await c.set_vel(0.4)  # and hit it again: a second contact
        await until(lambda: c.state.stalled, what="second stall")
        assert world.contact_count(0) == 2


# --- simulator commands ---------------------------------------------------------------------------------------


async def test_sim_set_pose_and_simstat_true_pose() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv, client(srv) as c:
        truth = await c.request_sim_truth(timeout=SIM_TIMEOUT)
        assert (truth.x, truth.y, truth.th) == (0.0, 0.0, 0.0)
        assert truth.raw.sim_interval == 100
        await c.sim_set_pose(-1.0, 0.5, math.radians(45))
        await sim_wait(world, 0.2)
        truth = await c.request_sim_truth(timeout=SIM_TIMEOUT)
        assert (truth.raw.true_x, truth.raw.true_y, truth.raw.true_th) == (-1000, 500, 45)
        assert world.pose(0) == pytest.approx((-1.0, 0.5, math.radians(45)))
        st = await c.wait_sip(SIM_TIMEOUT)
        assert st.pose == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)  # odometry unchanged by SIM_SET_POSE
        # SIM_STAT 2: one SIMSTAT right before every SIP, SIM_STAT 0 stops them
        seen: list[str] = []
        c.on_packet(lambda p: seen.append("stat" if isinstance(p, SimStat) else "sip" if isinstance(p, Sip)
                                         else "other"))
        await c.sim_stat(2)
        await until(lambda: seen.count("sip") >= 8, what="SIPs in SIM_STAT 2")
        first = seen.index("stat")
        tail = seen[first:]
        tail = tail[: len(tail) - len(tail) % 2]
        assert tail == ["stat", "sip"] * (len(tail) // 2)
        await c.sim_stat(0)
        await sim_wait(world, 0.3)
        n = seen.count("stat")
        await sim_wait(world, 0.5)
        assert seen.count("stat") == n


async def test_sim_reset_and_seto() -> None:
    world = World([RobotSpec("r1", P3DX, (1.0, 2.0, math.radians(30)))], np.random.default_rng(0))
    async with running(world, speed=SPEED) as srv, client(srv) as c:
        await drive_for(world, c, 0.3, 1.5)
        await c.stop()
        await until(lambda: world.velocity(0) == (0.0, 0.0), what="stopped")
        st = await c.wait_sip(SIM_TIMEOUT)
        assert st.x > 0.1
        true_before = world.pose(0)
        await c.reset_odometry()  # SETO: odometry 0, true pose stays
        await sim_wait(world, 0.3)
        st = await c.wait_sip(SIM_TIMEOUT)
        assert st.pose == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)
        assert world.pose(0) == pytest.approx(true_before)
        await c.set_vel(0.3)
        await sim_wait(world, 1.0)
        await c.sim_reset()  # back to the start pose, stopped, odometry 0
        await until(lambda: world.pose(0) == pytest.approx((1.0, 2.0, math.radians(30))), what="reset pose")
        await c.reset_odometry()  # re-anchor the client's unwrapper (the counters jumped)
        await sim_wait(world, 0.3)
        st = await c.wait_sip(SIM_TIMEOUT)
        assert st.pose == pytest.approx((0.0, 0.0, 0.0), abs=1e-3) and st.v == 0.0
        truth = await c.request_sim_truth(timeout=SIM_TIMEOUT)
        assert (truth.raw.true_x, truth.raw.true_y, truth.raw.true_th) == (1000, 2000, 30)


async def test_sim_reset_alone_zeroes_odometry_counters() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv:
        raw = await RawClient.open(srv.endpoints[0].port, world)
        try:
            await raw.handshake()
            await raw.command(Command.ENABLE, 1)
            await raw.command(Command.VEL, 400)
            await sim_wait(world, 1.5)
            await raw.send(CommandPacket(Command.SIM_RESET).encode())
            await sim_wait(world, 0.3)
            n = len(raw.sips())
            await raw.wait_count(PacketType.SIP_STOPPED, n + 1)
            last = raw.sips()[-1]
            assert (last.x, last.y, last.th, last.left_vel, last.right_vel) == (0, 0, 0, 0, 0)
        finally:
            await raw.close()


async def test_mover_position_over_time() -> None:
    # a 0.4 m x 2 m board coming straight at the robot at 0.5 m/s, then staying at x = 1 m
    mover = Mover("m1", Box(0.0, 0.0, 0.4, 2.0), ((3.0, 0.0), (1.0, 0.0)), speed=0.5, mode="once")
    world = world_with(movers=(mover,))
    front = P3DX.sonar_poses[3]

    def mover_x(t: float) -> float:
        return max(3.0 - 0.5 * t, 1.0)

    async with running(world, speed=SPEED) as srv, client(srv) as c:
        samples: list[tuple[float, float, float]] = []  # (t, mover x, front sonar range) at each SIP

        def record(st: StateSnapshot) -> None:
            samples.append((world.t, world.mover_poses()[0].x, st.sonar_ranges()[3] or 0.0))

        c.on_sip(record)
        await until(lambda: world.t >= 5.0, what="t = 5 s")
    assert len(samples) >= 40
    for t, mx, _ in samples:
        assert mx == pytest.approx(mover_x(t), abs=1e-9)  # along the path at 0.5 m/s
    # where the sonar puts the board: the SIP left a little before the client read world.t (generous lag)
    seen = [(t, r * math.cos(front.th) + front.x + 0.2) for t, _, r in samples]
    for t, x in seen:
        assert mover_x(t) - 1e-3 <= x <= mover_x(max(t - 0.3, 0.0)) + 1e-3, (t, x)
    ts, xs = np.array([t for t, x in seen if 1.2 < x < 2.9]), np.array([x for t, x in seen if 1.2 < x < 2.9])
    slope = np.polyfit(ts, xs, 1)[0]
    assert slope == pytest.approx(-0.5, abs=0.03)  # the sonar sees it come at its speed
    assert seen[-1][1] == pytest.approx(1.0, abs=1e-3)  # "once": it stays at the last waypoint


# --- bad input on the wire ------------------------------------------------------------------------------------


async def test_garbage_bad_checksums_unknown_and_mistyped_commands() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv:
        raw = await RawClient.open(srv.endpoints[0].port, world)
        try:
            await raw.send(b"WMS2\r\x00\xff\xfa")  # ARIA's serial preamble and noise before syncing
            await raw.handshake()
            await raw.command(Command.ENABLE, 1)
            await raw.command(Command.VEL, 200)
            await until(lambda: world.velocity(0)[0] >= 0.2, what="moving")
            session = srv.ports[0].session
            good_frame = CommandPacket.build(Command.VEL, 0).encode()
            bad_ck = good_frame[:-1] + bytes([good_frame[-1] ^ 0x55])
            await raw.send(b"hello robot \xfa\xfa\xfb" + bad_ck)  # garbage + a VEL 0 with a bad checksum
            await raw.send(encode_frame(bytes([Command.VEL, 0x2B, 3]) + b"abc"))  # VEL with a string
            await raw.send(encode_frame(bytes([Command.SIM_MESSAGE, 0x3B, 1, 0])))  # a string command with an int
            await raw.send(encode_frame(bytes([Command.VEL, 0x7E, 1, 0])))  # unknown argument type byte
            await raw.send(encode_frame(bytes([Command.VEL, 0x3B, 1])))  # truncated int
            await raw.send(CommandPacket(200, value=5).encode())  # an unknown command number
            await raw.send(CommandPacket(200, value=6).encode())
            await raw.send(CommandPacket(Command.DIGOUT, value=0x0101).encode())  # known, not emulated
            await raw.send(CommandPacket.build(Command.PULSE).encode())
            n = len(raw.sips())
            await sim_wait(world, 0.5)
            assert world.velocity(0)[0] == pytest.approx(0.2)  # none of it touched the robot
            fs = session.framer.stats
            assert fs.bad_checksums >= 1 and fs.garbage_bytes >= 12
            assert session.stats.bad_commands == 4
            assert session.stats.ignored_numbers >= {200, int(Command.DIGOUT)}
            assert session.stats.ignored_commands >= 3
            await raw.wait_count(PacketType.SIP_STOPPED, n + 3)  # still serving
            await raw.command(Command.VEL, 0)
            await until(lambda: world.velocity(0)[0] == 0.0, what="VEL 0 obeyed")
        finally:
            await raw.close()


async def test_oversized_and_split_frames() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv:
        raw = await RawClient.open(srv.endpoints[0].port, world)
        try:
            await raw.handshake()
            await raw.send(b"\xfa\xfb\xff" + bytes(40))  # a count beyond the 204-byte limit
            frame = CommandPacket.build(Command.ENABLE, 1).encode() + CommandPacket.build(Command.VEL, 250).encode()
            for b in frame:  # one byte at a time
                await raw.send(bytes([b]))
            await until(lambda: world.velocity(0)[0] >= 0.25, what="moving after split frames")
            assert srv.ports[0].session.framer.stats.bad_counts >= 1
        finally:
            await raw.close()


# --- connection life cycle ------------------------------------------------------------------------------------


async def test_close_then_new_client_gets_fresh_odometry() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv:
        async with client(srv) as c:
            await drive_for(world, c, 0.3, 1.5)
            await c.set_rot_vel(math.radians(20))
            await sim_wait(world, 0.5)
            assert c.state.x > 0.1
        # the client sent ENABLE 0 and CLOSE 1; the robot stops, the port takes the next client at once
        await until(lambda: world.velocity(0) == (0.0, 0.0), what="stopped after CLOSE")
        true_pose = world.pose(0)
        assert true_pose[0] > 0.1
        async with client(srv) as c2:
            st = c2.state
            assert st.pose == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)
            truth = await c2.request_sim_truth(timeout=SIM_TIMEOUT)
            assert truth.x == pytest.approx(true_pose[0], abs=1e-3)
            assert truth.y == pytest.approx(true_pose[1], abs=1e-3)
            # the new odometry frame starts at the true pose: driving straight on is +x in it
            await drive_for(world, c2, 0.3, 1.2)
            st = await c2.wait_sip(SIM_TIMEOUT)
            assert st.x > 0.05 and abs(st.y) < 1e-3
        stats = srv.ports[0].stats
        assert stats.accepted == 2 and stats.rejected_busy == 0
        assert srv.ports[0].session.stats.sessions == 2


async def test_dropped_client_frees_port_and_stops_robot() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv:
        raw = await RawClient.open(srv.endpoints[0].port, world)
        await raw.handshake()
        await raw.command(Command.ENABLE, 1)
        await raw.command(Command.VEL, 300)
        await until(lambda: world.velocity(0)[0] > 0.1, what="moving")
        await raw.close()  # no CLOSE: the connection just drops
        await until(lambda: world.velocity(0)[0] == 0.0, what="stopped after the drop")
        async with client(srv) as c:
            assert c.state.pose == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)


async def test_second_client_on_busy_port_is_closed_and_first_keeps_working() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv, client(srv) as c:
        port = srv.endpoints[0].port
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        try:
            writer.write(CommandPacket(0).encode())  # SYNC0
            data = await asyncio.wait_for(reader.read(100), TIMEOUT)
            assert data == b""  # closed at once, without a byte
        finally:
            writer.close()
            await writer.wait_closed()
        assert srv.ports[0].stats.rejected_busy == 1
        await drive_for(world, c, 0.3, 1.2)
        st = await c.wait_sip(SIM_TIMEOUT)
        assert st.x > 0.05 and c.is_connected


async def test_two_robots_on_two_ports_are_independent() -> None:
    world = World.empty(2)
    async with running(world, speed=SPEED) as srv, client(srv, 0) as c1, client(srv, 1) as c2:
        assert srv.endpoints[0].port != srv.endpoints[1].port
        assert [e.name for e in srv.endpoints] == ["r1", "r2"]
        await c1.enable_motors()
        await c1.set_vel(0.3)
        await sim_wait(world, 1.5)
        s1, s2 = await c1.wait_sip(SIM_TIMEOUT), await c2.wait_sip(SIM_TIMEOUT)
        assert s1.x > 0.1 and s2.x == 0.0
        assert world.pose(1) == (0.0, 1.0, 0.0)


async def test_consecutive_ports_from_base() -> None:
    for _ in range(20):  # another program may hold a port just after a free one: try another base
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            base = s.getsockname()[1]
        try:
            async with running(World.empty(3), speed=SPEED, port=base) as srv:
                assert [e.port for e in srv.endpoints] == [base, base + 1, base + 2]
                assert srv.endpoints[1].describe() == f"robot 2 r2 listening on 127.0.0.1:{base + 1}"
                return
        except OSError:
            continue
    pytest.fail("no three consecutive free ports in 20 tries")


async def test_handshake_timeout_drops_a_client_that_never_syncs() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED, handshake_timeout_s=0.3) as srv:
        raw = await RawClient.open(srv.endpoints[0].port, world)
        try:
            await asyncio.wait_for(raw.eof.wait(), TIMEOUT)
            assert srv.ports[0].stats.handshake_timeouts == 1
        finally:
            await raw.close()
        async with client(srv) as c:  # the port is free again
            assert c.is_connected


async def test_command_62_never_exits() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED, allow_sim_exit=True) as srv, client(srv) as c:
        for v in (1, 0, 2, 3):
            await c.send(CommandPacket.build(Command.BATTERYINFO, v))
        await sim_wait(world, 2.5)
        assert srv.exit_code is None and c.is_connected
        await c.wait_sip(SIM_TIMEOUT)


async def test_sim_exit_ignored_unless_allowed() -> None:
    world = World.empty(1)
    async with running(world, speed=SPEED) as srv, client(srv) as c:
        await c.send(CommandPacket.build(Command.SIM_EXIT, 3))
        await sim_wait(world, 2.5)
        assert srv.exit_code is None and c.is_connected
        assert Command.SIM_EXIT in srv.ports[0].session.stats.ignored_numbers
        await c.wait_sip(SIM_TIMEOUT)
    world = World.empty(1)
    async with running(world, speed=SPEED, allow_sim_exit=True) as srv, client(srv) as c:
        await c.send(CommandPacket.build(Command.SIM_EXIT, 3))
        code = await asyncio.wait_for(srv.run(), TIMEOUT)
        assert code == 3
        assert world.t >= 1.5  # MobileSim exits 1.5 s after the command


async def test_close_closes_every_connection() -> None:
    world = World.empty(2)
    srv = EmulatorServer(world, ServerConfig(port=0))
    await srv.start()
    raws = [await RawClient.open(e.port, world) for e in srv.endpoints]
    for r in raws:
        await r.handshake()
    await srv.close()
    for r in raws:
        await asyncio.wait_for(r.eof.wait(), TIMEOUT)
        await r.close()
    assert not srv.connections
