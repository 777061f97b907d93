"""A minimal robot side for tests and benchmarks (not the emulator: no world, no sonar model, no accel limits).

``SimpleRobot`` answers the handshake with ``arcos.sync.RobotSync`` (identity "dcf2-simple", "Pioneer",
"p3dx"), sends a CONFIG (serial "SIM", real velocity/acceleration values, ``reset_baud`` configurable),
sends a SIP every ``sip_period`` clock seconds with 16 sonar at max range, and integrates VEL/RVEL (and
VEL2) directly, so a client sees its odometry move. Over a transport with ``set_baud`` (serial) it acts on
HOSTBAUD. It runs over any ``arcos.transport`` (memory pair, ``SimpleRobotServer`` on TCP, a pty end).
Every received command is recorded in ``received`` as (clock time, CommandPacket) for tests.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from dataclasses import dataclass
from types import TracebackType

from arcos.clock import Clock, WallClock
from arcos.codec import encode_robot_packet
from arcos.commands import CommandPacket, decode_command
from arcos.constants import Command, PacketType
from arcos.errors import RemoteProtocolError
from arcos.framing import Framer, encode_frame
from arcos.packets import ConfigPacket, RobotPacket, SimStat, Sip, SonarReading, SyncReply
from arcos.params import P3DX, RobotParams
from arcos.sync import Closed, CommandReceived, Opened, RobotSync, SessionStarted
from arcos.transport.base import Transport
from arcos.transport.tcp import TcpTransport
from arcos.units import Units, wrap_angle

__all__ = ["SimpleRobot", "SimpleRobotServer"]

_HOSTBAUD_BAUDS = {0: 9600, 1: 19200, 2: 38400, 3: 57600, 4: 115200}
_MOTION = (Command.ENABLE, Command.VEL, Command.RVEL, Command.ROTATE, Command.VEL2, Command.STOP, Command.ESTOP)


@dataclass(slots=True)
class _Body:
    x: float = 0.0  # odometry, m
    y: float = 0.0
    th: float = 0.0
    v: float = 0.0  # m/s
    w: float = 0.0  # rad/s
    off_x: float = 0.0  # true pose = odometry + offset (SIM_SET_POSE / SETO)
    off_y: float = 0.0
    off_th: float = 0.0


class SimpleRobot:
    """One robot; ``serve(transport)`` runs one connection until CLOSE or end of stream."""

    def __init__(self, *, clock: Clock | None = None, params: RobotParams = P3DX, name: str = "dcf2-simple",
                 reset_baud: int = 0, sip_period: float = 0.1) -> None:
        self.clock: Clock = clock or WallClock()
        self.params = params
        self.units = Units(params)
        self.name = name
        self.reset_baud = reset_baud
        self.sip_period = sip_period
        self.identity = SyncReply(2, name, params.robot_class, params.subtype)
        self.sending_sips = True  # tests switch this off to make the client lose the connection
        self.received: list[tuple[float, CommandPacket]] = []
        self.motors = False
        self.sonar = True
        self.sim_stat_mode = 0
        self.sips_sent = 0
        self.sessions = 0
        self.body = _Body()
        self._last_step: float | None = None

    # --- packets -------------------------------------------------------------------------------------------

    def config_packet(self) -> ConfigPacket:
        p = self.params
        return ConfigPacket(
            robot_type=p.robot_class, subtype=p.subtype, serial_number="SIM", four_mots=0,
            rot_vel_top=round(math.degrees(p.max_rot_vel)), trans_vel_top=round(p.max_vel * 1000),
            rot_accel_top=round(math.degrees(p.rot_accel)), trans_accel_top=round(p.trans_accel * 1000),
            pwm_max=400, name=self.name, sip_cycle=round(self.sip_period * 1000), host_baud=0, aux1_baud=0,
            has_gripper=0, front_sonar=1, rear_sonar=1, low_battery=0, rev_count=0,
            watchdog=round(p.watchdog_s * 1000), normal_mpacs=0, stall_val=0, stall_count=0, joy_vel=0,
            joy_rot_vel=0, rot_vel_max=round(math.degrees(p.rot_vel_max_default)),
            trans_vel_max=round(p.trans_vel_max_default * 1000), rot_accel=round(math.degrees(p.rot_accel)),
            rot_decel=round(math.degrees(p.rot_decel)), rot_kp=0, rot_kv=0, rot_ki=0,
            trans_accel=round(p.trans_accel * 1000), trans_decel=round(p.trans_decel * 1000), trans_kp=0,
            trans_kv=0, trans_ki=0, front_bumps=0, rear_bumps=0, has_charger=0, sonar_cycle=0,
            reset_baud=self.reset_baud,
        )

    def sip(self) -> Sip:
        u, b = self.units, self.body
        left, right = u.wheels_raw(b.v, b.w)
        flags = (1 if self.motors else 0) | (0x1E if self.sonar else 0)
        sonar = tuple(SonarReading(i, u.range_raw(self.params.sonar_max_range))
                      for i in range(len(self.params.sonar_poses))) if self.sonar else ()
        moving = b.v != 0.0 or b.w != 0.0
        return Sip(x=u.position_raw(b.x), y=u.position_raw(b.y), th=u.heading_raw(b.th),
                   left_vel=left, right_vel=right, battery=130,
                   stall_bumpers=0, control=0, flags=flags, compass=0, sonar=sonar, grip_state=0, an_port=0,
                   analog=0, digin=0xFF, digout=0xFF, battery_x10=130, charge_state=0,
                   rot_vel=u.rotvel_raw(b.w), fault_flags=0, lat_vel=0, temperature=-127, state_of_charge=0,
                   ptype=PacketType.SIP_MOVING if moving else PacketType.SIP_STOPPED)

    def simstat(self) -> SimStat:
        b = self.body
        c, s = math.cos(b.off_th), math.sin(b.off_th)
        tx, ty = b.off_x + c * b.x - s * b.y, b.off_y + s * b.x + c * b.y
        tth = wrap_angle(b.th + b.off_th)
        return SimStat(true_x=round(tx * 1000), true_y=round(ty * 1000), true_th=round(math.degrees(tth)))

    # --- motion --------------------------------------------------------------------------------------------

    def step(self, now: float) -> None:
        """Integrate the commanded (v, ω) up to ``now`` (exact arcs; no acceleration limits)."""
        last = self._last_step
        self._last_step = now
        if last is None or not self.motors:
            return
        dt = now - last
        b = self.body
        if b.w == 0.0:
            b.x += b.v * dt * math.cos(b.th)
            b.y += b.v * dt * math.sin(b.th)
        else:
            th1 = b.th + b.w * dt
            b.x += b.v / b.w * (math.sin(th1) - math.sin(b.th))
            b.y -= b.v / b.w * (math.cos(th1) - math.cos(b.th))
            b.th = wrap_angle(th1)
        b.th = wrap_angle(b.th)

    def _new_session(self) -> None:
        self._new_session_odometry()  # true pose kept, odometry back to 0 (MobileSim's newSession)
        self.body.v = self.body.w = 0.0
        self.motors = False
        self.sonar = True
        self.sim_stat_mode = 0
        self.sessions += 1

    async def _command(self, cmd: CommandPacket, tr: Transport) -> None:
        c = cmd.command
        if c in _MOTION:
            self._motion(cmd)
        elif c == Command.SONAR:
            self.sonar = cmd.int_or(0) != 0
        elif c == Command.CONFIG:
            await tr.write(encode_frame(encode_robot_packet(self.config_packet())))
        elif c == Command.SETO:
            self._new_session_odometry()
        elif c == Command.SIM_SET_POSE and cmd.pose is not None:
            self._set_true_pose(cmd.pose)
        elif c == Command.SIM_RESET:
            self.body = _Body()
        elif c == Command.SIM_STAT:
            self.sim_stat_mode = cmd.int_or(0)
            if self.sim_stat_mode == 1:
                await tr.write(encode_frame(encode_robot_packet(self.simstat())))
                self.sim_stat_mode = 0
        elif c == Command.HOSTBAUD:
            baud = _HOSTBAUD_BAUDS.get(cmd.int_or(-1))
            set_baud = getattr(tr, "set_baud", None)
            if baud is not None and set_baud is not None:
                set_baud(baud)

    def _motion(self, cmd: CommandPacket) -> None:
        """ENABLE, VEL, RVEL/ROTATE, VEL2, STOP and ESTOP: the body's velocities."""
        c = cmd.command
        b = self.body
        if c == Command.ENABLE:
            self.motors = cmd.int_or(0) != 0
            if not self.motors:
                b.v = b.w = 0.0
        elif c == Command.VEL:
            b.v = cmd.int_or(0) / 1000.0
        elif c in (Command.RVEL, Command.ROTATE):
            b.w = math.radians(cmd.int_or(0))
        elif c == Command.VEL2:
            lb, rb = cmd.bytes_pair
            left, right = lb * self.params.vel2_divisor / 1000.0, rb * self.params.vel2_divisor / 1000.0
            b.v = (left + right) / 2.0
            b.w = (right - left) * 1000.0 / 2.0 * self.params.diff_conv
        else:  # STOP, ESTOP
            b.v = b.w = 0.0

    def _set_true_pose(self, pose: tuple[int, int, int]) -> None:
        """SIM_SET_POSE: the offset that puts the true pose at ``pose`` (mm, mm, degrees), odometry unchanged."""
        b = self.body
        x, y, th = pose[0] / 1000.0, pose[1] / 1000.0, math.radians(pose[2])
        b.off_th = wrap_angle(th - b.th)
        c2, s2 = math.cos(b.off_th), math.sin(b.off_th)
        b.off_x, b.off_y = x - (c2 * b.x - s2 * b.y), y - (s2 * b.x + c2 * b.y)

    def _new_session_odometry(self) -> None:
        b = self.body
        c, s = math.cos(b.off_th), math.sin(b.off_th)
        b.off_x, b.off_y = b.off_x + c * b.x - s * b.y, b.off_y + s * b.x + c * b.y
        b.off_th = wrap_angle(b.off_th + b.th)
        b.x = b.y = b.th = 0.0

    # --- serving -------------------------------------------------------------------------------------------

    async def _send(self, tr: Transport, pkt: RobotPacket) -> None:
        await tr.write(encode_frame(encode_robot_packet(pkt)))

    async def _sip_loop(self, tr: Transport) -> None:
        clock = self.clock
        nxt = clock.now()
        while True:
            nxt += self.sip_period
            await clock.sleep_until(nxt)
            now = clock.now()
            self.step(now)
            if self.sending_sips:
                if self.sim_stat_mode == 2:
                    await self._send(tr, self.simstat())
                await self._send(tr, self.sip())
                self.sips_sent += 1

    async def serve(self, tr: Transport) -> None:
        """Serve one client over ``tr`` until it sends CLOSE or the stream ends; closes ``tr``."""
        sync = RobotSync(self.identity)
        framer = Framer()
        sips: asyncio.Task[None] | None = None
        try:
            while True:
                try:
                    data = await tr.read(timeout=self.clock.to_wall(30.0))
                except TimeoutError:
                    continue
                if not data:
                    return
                for body in framer.feed(data):
                    try:
                        cmd = decode_command(body)
                    except RemoteProtocolError:
                        continue
                    now = self.clock.now()
                    self.received.append((now, cmd))
                    events = sync.receive(cmd, now)
                    for out in sync.data_to_send():
                        await tr.write(out)
                    for ev in events:
                        if isinstance(ev, SessionStarted):
                            self._new_session()
                        elif isinstance(ev, Opened):
                            if sips is None:
                                self._last_step = self.clock.now()
                                sips = asyncio.create_task(self._sip_loop(tr), name="simple-robot-sips")
                        elif isinstance(ev, Closed):
                            return
                        elif isinstance(ev, CommandReceived):
                            self.step(now)
                            await self._command(ev.command, tr)
        except (OSError, ConnectionError):
            return
        finally:
            if sips is not None:
                sips.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await sips
            tr.close()
            await tr.wait_closed()

    def commands(self, command: Command) -> list[CommandPacket]:
        """The received commands with this number, in order."""
        return [c for _, c in self.received if c.command == command]


class SimpleRobotServer:
    """``SimpleRobot`` on a TCP port (``port=0``: ephemeral), one client at a time like MobileSim.

    ``async with SimpleRobotServer(robot) as srv: ... srv.port``. Closing also ends the connections.
    """

    def __init__(self, robot: SimpleRobot, host: str = "127.0.0.1", port: int = 0) -> None:
        self.robot = robot
        self.host = host
        self._port = port
        self._server: asyncio.Server | None = None
        self._conns: set[asyncio.Task[None]] = set()
        self._transports: set[TcpTransport] = set()

    @property
    def port(self) -> int:
        assert self._server is not None
        return int(self._server.sockets[0].getsockname()[1])

    async def _on_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        tr = TcpTransport(reader, writer)
        self._transports.add(tr)
        task = asyncio.current_task()
        if task is not None:
            self._conns.add(task)
        try:
            await self.robot.serve(tr)
        except asyncio.CancelledError:
            pass  # shutting down; asyncio's stream callback must not see a cancelled task
        finally:
            self._transports.discard(tr)
            if task is not None:
                self._conns.discard(task)

    async def start(self) -> None:
        self._server = await asyncio.start_server(self._on_client, self.host, self._port)

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
        for tr in list(self._transports):
            tr.close()
        for t in list(self._conns):
            t.cancel()
        for t in list(self._conns):
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        if self._server is not None:
            with contextlib.suppress(Exception):
                async with asyncio.timeout(2.0):
                    await self._server.wait_closed()
            self._server = None

    async def __aenter__(self) -> SimpleRobotServer:
        await self.start()
        return self

    async def __aexit__(self, et: type[BaseException] | None, e: BaseException | None,
                        tb: TracebackType | None) -> None:
        await self.close()
