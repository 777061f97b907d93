"""Faults: a controller killed or frozen mid-drive, an emulator that dies or a link that goes dead, a client that
stops reading, and clients that hold a robot port without using it.

Stopping distances and notice times are measured and printed (``pytest -s``); the assertions leave generous
margins so that a slow machine does not fail them.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import math
import os
import re
import signal
import socket
import sys
import time
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from arcos.client import RobotClient, connect_tcp
from arcos.clock import ScaledClock
from arcos.commands import CommandPacket
from arcos.constants import Command
from emulator.server import EmulatorServer, ServerConfig
from emulator.world import World
from tests.wire_helpers import open_wire

ROOT = Path(__file__).resolve().parents[1]
WATCHDOG_S = 2.0  # P3DX CONFIG watchdog
DECEL = 0.3  # m/s^2, P3DX TransDecel
V_FULL = 0.4  # m/s, the planner's v_max


async def _spawn(*args: str, stdout: int | None = None, log: Path | None = None) -> asyncio.subprocess.Process:
    err = log.open("wb") if log is not None else asyncio.subprocess.DEVNULL
    try:
        return await asyncio.create_subprocess_exec(sys.executable, *args, cwd=ROOT, stdout=stdout or
                                                    asyncio.subprocess.DEVNULL, stderr=err)
    finally:
        if log is not None:
            err.close()  # type: ignore[union-attr]


async def _reap(proc: asyncio.subprocess.Process) -> None:
    if proc.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            proc.kill()
    with contextlib.suppress(Exception):
        await asyncio.wait_for(proc.wait(), 10.0)


async def _until(cond: object, what: str, timeout: float) -> None:
    assert callable(cond)
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.005)


@contextlib.asynccontextmanager
async def driven(client: RobotClient, v: float) -> AsyncIterator[list[float]]:
    """Drive ``client``'s robot at ``v`` with a command every 40 ms (as the control loop); yields its speeds."""
    speeds: list[float] = []

    async def loop() -> None:
        await client.enable_motors()
        while True:
            await client.drive(v, 0.0)
            speeds.append(client.state.v)
            await asyncio.sleep(0.04)

    task = asyncio.create_task(loop(), name="fault-driver")
    try:
        yield speeds
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await task


# --- (a) the controller dies mid-drive ------------------------------------------------------------------------


@pytest.mark.parametrize("how", ["kill", "freeze"])
async def test_controller_killed_at_full_speed_robot_stops_others_carry_on(how: str, tmp_path: Path) -> None:
    """SIGKILL closes the socket (the emulator stops the robot at once); SIGSTOP leaves it open and silent
    (the watchdog must stop the robot after 2 s). Robot 2, driven by another client, is not disturbed."""
    world = World.empty(2)
    async with EmulatorServer(world, ServerConfig(port=0)) as srv:
        p1, p2 = (e.port for e in srv.endpoints)
        other = await connect_tcp("127.0.0.1", p2, lost_after=3.0)
        proc = await _spawn("-m", "controller", "drive", "--host", "127.0.0.1", "--port", str(p1), "--goal",
                            "10,0", log=tmp_path / "drive.err")
        try:
            async with driven(other, 0.3):
                await _until(lambda: world.velocity(0)[0] >= V_FULL * 0.95, "robot 1 at full speed", 30.0)
                v0 = world.velocity(0)[0]
                t0, (x0, y0, _) = world.t, world.pose(0)
                os.kill(proc.pid, signal.SIGKILL if how == "kill" else signal.SIGSTOP)
                await _until(lambda: world.drive.v_cmd[0] == 0.0, "robot 1 told to stop", WATCHDOG_S + 3.0)
                t_cmd = world.t - t0
                await _until(lambda: world.velocity(0)[0] == 0.0, "robot 1 at rest", WATCHDOG_S + 8.0)
                t_rest = world.t - t0
                x1, y1, _ = world.pose(0)
                dist = math.hypot(x1 - x0, y1 - y0)
                v_other = world.velocity(1)[0]
            print(f"\n[{how}] v={v0:.3f} m/s: stop ordered after {t_cmd:.2f} s, at rest after {t_rest:.2f} s, "
                  f"stopping distance {dist:.3f} m; robot 2 at {v_other:.3f} m/s")
            assert t_cmd <= WATCHDOG_S + 0.3  # one SIP period of slack for the check
            assert t_rest <= WATCHDOG_S + v0 / DECEL + 0.5
            assert dist <= v0 * (WATCHDOG_S + 0.3) + v0 * v0 / (2 * DECEL) + 0.05
            stats = srv.ports[0].session.stats
            if how == "freeze":
                assert stats.watchdog_stops == 1 and t_cmd >= WATCHDOG_S - 0.05
            assert v_other == pytest.approx(0.3, abs=0.01) and other.is_connected
        finally:
            if how == "freeze":
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, signal.SIGCONT)
            await _reap(proc)
            await other.close()


# --- (b) the emulator dies or the link goes dead ----------------------------------------------------------------


class Proxy:
    """A transparent TCP relay that can turn into a black hole (a pulled cable: no FIN, no bytes)."""

    def __init__(self, upstream_port: int) -> None:
        self.upstream_port = upstream_port
        self.black_hole = False
        self.up_bytes = 0
        self.tasks: set[asyncio.Task[None]] = set()
        self.writers: list[asyncio.StreamWriter] = []
        self.server: asyncio.Server | None = None

    async def start(self) -> int:
        self.server = await asyncio.start_server(self._serve, "127.0.0.1", 0)
        port: int = self.server.sockets[0].getsockname()[1]
        return port

    async def _serve(self, r: asyncio.StreamReader, w: asyncio.StreamWriter) -> None:
        ur, uw = await asyncio.open_connection("127.0.0.1", self.upstream_port)
        self.writers += [w, uw]
        for src, dst, up in ((r, uw, True), (ur, w, False)):
            t = asyncio.create_task(self._pump(src, dst, up), name="proxy-pump")
            self.tasks.add(t)

    async def _pump(self, src: asyncio.StreamReader, dst: asyncio.StreamWriter, up: bool) -> None:
        with contextlib.suppress(ConnectionError, OSError):
            while data := await src.read(4096):
                if self.black_hole:
                    continue
                if up:
                    self.up_bytes += len(data)
                dst.write(data)
            if not self.black_hole:
                dst.close()  # pass the end of the stream on

    async def close(self) -> None:
        for t in self.tasks:
            t.cancel()
        for t in self.tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        for w in self.writers:
            w.close()
        if self.server is not None:
            self.server.close()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self.server.wait_closed(), 2.0)


async def _emulator(robots: int) -> tuple[asyncio.subprocess.Process, list[int]]:
    proc = await _spawn("-m", "emulator", "--port", "0", "--robots", str(robots), stdout=asyncio.subprocess.PIPE)
    ports: list[int] = []
    assert proc.stdout is not None
    while len(ports) < robots:
        line = (await asyncio.wait_for(proc.stdout.readline(), 20.0)).decode()
        m = re.search(r"listening on [\d.]+:(\d+)", line)
        assert m, f"unexpected emulator output {line!r}"
        ports.append(int(m.group(1)))
    return proc, ports


@pytest.mark.parametrize("fault", ["emulator-killed", "emulator-frozen", "link-dead"])
async def test_controller_drive_exits_2_when_the_link_is_lost(fault: str, tmp_path: Path) -> None:
    lost_after = 1.0
    emu, (port,) = await _emulator(1)
    proxy = Proxy(port)
    drive: asyncio.subprocess.Process | None = None
    try:
        pport = await proxy.start()
        drive = await _spawn("-m", "controller", "drive", "--port", str(pport), "--goal", "10,0", "--lost-after",
                             str(lost_after), log=tmp_path / "drive.err")
        await _until(lambda: proxy.up_bytes > 600, "the controller driving (its commands flowing)", 30.0)
        t0 = time.monotonic()
        if fault == "emulator-killed":
            emu.kill()
        elif fault == "emulator-frozen":
            emu.send_signal(signal.SIGSTOP)
        else:
            proxy.black_hole = True
        rc = await asyncio.wait_for(drive.wait(), lost_after + 20.0)
        noticed = time.monotonic() - t0
        err = (tmp_path / "drive.err").read_text()
        print(f"\n[{fault}] controller drive exited {rc} after {noticed:.2f} s (lost_after {lost_after} s)")
        assert rc == 2, err
        assert "connection lost" in err and "Traceback" not in err
        assert noticed <= lost_after + 5.0
        if fault != "emulator-killed":
            assert noticed >= lost_after * 0.9  # nothing told it earlier: its own timer did
    finally:
        if fault == "emulator-frozen":
            with contextlib.suppress(ProcessLookupError):
                emu.send_signal(signal.SIGCONT)
        if drive is not None:
            await _reap(drive)
        await proxy.close()
        await _reap(emu)


async def test_client_notices_a_dead_emulator_within_lost_after() -> None:
    """In process, for the figure: the client's lost notice time after the emulator stops sending."""
    world = World.empty(1)
    srv = EmulatorServer(world, ServerConfig(port=0))
    await srv.start()
    client = await connect_tcp("127.0.0.1", srv.endpoints[0].port, lost_after=0.5)
    try:
        assert srv._loop_task is not None
        srv._loop_task.cancel()  # the world loop dies: no more SIPs, the socket stays open
        t0 = time.monotonic()
        err = await asyncio.wait_for(client.wait_lost(), 5.0)
        noticed = time.monotonic() - t0
        print(f"\nno SIPs: client lost after {noticed:.3f} s (lost_after 0.5 s): {err}")
        assert 0.4 <= noticed <= 0.5 + 1.0
    finally:
        await client.close()
        await srv.close()


# --- (c) a client that stops reading ------------------------------------------------------------------------


async def test_client_that_stops_reading_is_bounded_and_does_not_disturb_others() -> None:
    speed, limit = 10.0, 8192
    world = World.empty(2)
    cfg = ServerConfig(port=0, speed=speed, write_buffer_limit=limit)
    async with EmulatorServer(world, cfg) as srv:
        p1, p2 = (e.port for e in srv.endpoints)
        loop = asyncio.get_running_loop()
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
        sock.setblocking(False)
        other: RobotClient | None = None
        try:
            await loop.sock_connect(sock, ("127.0.0.1", p1))
            for k in range(3):
                await loop.sock_sendall(sock, CommandPacket(k).encode())
                await asyncio.wait_for(loop.sock_recv(sock, 256), 5.0)
            await loop.sock_sendall(sock, CommandPacket.build(Command.OPEN, 1).encode()
                                    + CommandPacket.build(Command.SIM_STAT, 2).encode())
            tr = next(iter(srv.connections))
            tr.get_extra_info("socket").setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)  # a slow link
            # from here on client 1 never reads; it keeps the link alive with a PULSE now and then
            other = await connect_tcp("127.0.0.1", p2, clock=ScaledClock(speed))
            arrivals: list[float] = []
            other.on_sip(lambda _st: arrivals.append(world.t))
            stats = srv.ports[0].stats

            async def pulse() -> None:
                await loop.sock_sendall(sock, CommandPacket(0).encode())

            await _until(lambda: stats.dropped_sips > 0, "SIPs for the stalled client dropped", 20.0)
            await pulse()
            t_start, dropped0, n0 = world.t, stats.dropped_sips, len(arrivals)
            window = 20.0  # simulated seconds
            while world.t < t_start + window:
                await pulse()
                await asyncio.sleep(0.1)
                assert tr.get_write_buffer_size() <= limit + 512
            got = [t for t in arrivals[n0:] if t <= t_start + window]
            gaps = [b - a for a, b in itertools.pairwise(got)]
            buffered = tr.get_write_buffer_size()
            print(f"\nstalled client: {stats.dropped_sips - dropped0} SIPs dropped in {window:.0f} s, "
                  f"{buffered} bytes queued (limit {limit}); other robot: {len(got)} SIPs, "
                  f"max gap {max(gaps):.3f} s simulated")
            assert stats.dropped_sips - dropped0 >= window / 0.1 * 0.8  # nearly every SIP and SIMSTAT dropped
            assert abs(len(got) - window / 0.1) <= 3
            assert max(gaps) <= 0.2 + 1e-6
            assert other.is_connected
        finally:
            sock.close()
            if other is not None:
                await other.close()


# --- (d) clients that hold a port without using it ---------------------------------------------------------------


async def _handshake_ok(port: int, speed: float) -> None:
    c = await connect_tcp("127.0.0.1", port, clock=ScaledClock(speed), timeout=5.0)
    try:
        await c.wait_sip(timeout=5.0)
    finally:
        await c.close()


async def test_busy_port_silent_and_unsynced_clients_never_block_the_port() -> None:
    speed = 4.0
    world = World.empty(1)
    cfg = ServerConfig(port=0, speed=speed, handshake_timeout_s=0.5, idle_timeout_s=4.0)
    async with EmulatorServer(world, cfg) as srv:
        port, ps, session = srv.endpoints[0].port, srv.ports[0].stats, srv.ports[0].session
        # a second client on a busy port: closed at once, without a byte; the first carries on
        a = await open_wire(port)
        await a.handshake()
        b = await open_wire(port)
        await asyncio.wait_for(b.eof.wait(), 2.0)
        assert b.bytes_in == 0 and ps.rejected_busy == 1
        sips = a.sips()
        await a.until(lambda: a.sips() >= sips + 3, "SIPs to the first client")
        await a.send(CommandPacket.build(Command.CLOSE, 1).encode())
        await asyncio.wait_for(a.eof.wait(), 2.0)
        await a.close()
        await b.close()
        await _handshake_ok(port, speed)
        # a client that connects and never syncs (silent, or sending junk): dropped after handshake_timeout_s
        for junk in (b"", b"WMS2\r\xfa\xfb\x07junk"):
            c = await open_wire(port)
            t0 = time.monotonic()
            while not c.eof.is_set() and time.monotonic() - t0 < 5.0:
                if junk:
                    await c.send(junk)
                await asyncio.sleep(0.05)
            held = time.monotonic() - t0
            print(f"\nunsynced client ({'junk' if junk else 'silent'}) dropped after {held:.2f} s wall")
            assert c.eof.is_set() and held <= 0.5 + 1.5
            await c.close()
            await _handshake_ok(port, speed)
        assert ps.handshake_timeouts == 2
        # a client that syncs and then sends nothing: watchdog stop, then dropped after idle_timeout_s
        d = await open_wire(port)
        await d.handshake()
        await d.send(CommandPacket.build(Command.VEL, 300).encode())
        t0 = world.t
        await _until(lambda: world.velocity(0)[0] > 0.2, "the robot moving", 5.0)
        await asyncio.wait_for(d.eof.wait(), 4.0 / speed + 3.0)
        held = world.t - t0
        print(f"silent client: watchdog stops {session.stats.watchdog_stops}, dropped after {held:.2f} s simulated")
        assert session.stats.watchdog_stops == 1 and ps.idle_timeouts == 1
        assert world.drive.v_cmd[0] == 0.0
        await d.close()
        await _handshake_ok(port, speed)
        assert ps.accepted == 8 and srv.ports[0].writer is None
