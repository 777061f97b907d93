"""Security: the emulator binds to 127.0.0.1 unless told otherwise, caps the connections it holds and
the frames it accepts, gives up partial frames after ARIA's inter-byte timeout, and honours SIM_EXIT and SIM_CTRL
map loading only behind their flags (map loading is refused even then: the world cannot swap maps)."""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path

import pytest

from arcos.checksum import checksum
from arcos.codec import decode_robot_packet
from arcos.commands import CommandPacket
from arcos.constants import ArgType, Command, PacketType
from arcos.framing import Framer
from arcos.packets import MapChanged
from emulator.cli import build_parser
from emulator.server import SIP_TIMES_KEPT, EmulatorServer, ServerConfig
from emulator.session import RobotSession
from emulator.world import World
from tests.emulator_helpers import running, until
from tests.leaks import no_leaked_tasks  # noqa: F401  (autouse: no task left behind)
from tests.wire_helpers import open_wire

ROOT = Path(__file__).resolve().parents[1]




def open_session(**kw: object) -> RobotSession:
    s = RobotSession(World.empty(1), 0, **kw)  # type: ignore[arg-type]
    s.connection_made()
    for k in range(3):
        s.data_received(CommandPacket(k).encode())
    s.data_received(CommandPacket.build(Command.OPEN, 1).encode() + CommandPacket.build(Command.ENABLE, 1).encode())
    assert s.open
    return s


def frames_of(out: list[bytes]) -> list[object]:
    f = Framer()
    return [decode_robot_packet(b) for chunk in out for b in f.feed(chunk)]


def sim_ctrl(op: int, name: str) -> bytes:
    raw = name.encode()
    body = bytes((Command.SIM_CTRL, ArgType.POSINT, op, 0)) + len(raw).to_bytes(2, "little") + raw + b"\0"
    return b"\xfa\xfb" + bytes((len(body) + 2,)) + body + checksum(body).to_bytes(2, "big")


# --- bind address ----------------------------------------------------------------------------------------------


async def test_binds_to_loopback_by_default() -> None:
    assert ServerConfig().host == "127.0.0.1"
    assert build_parser().parse_args([]).host == "127.0.0.1"
    async with running(World.empty(2)) as srv:
        for s in srv._servers:
            assert [sock.getsockname()[0] for sock in s.sockets] == ["127.0.0.1"]
        assert all(e.host == "127.0.0.1" for e in srv.endpoints)


# --- connection cap ----------------------------------------------------------------------------------------------


async def test_connections_over_the_cap_are_closed_at_once_and_the_port_serves_later() -> None:
    async with running(World.empty(2), max_connections=1) as srv:
        p1, p2 = (e.port for e in srv.endpoints)
        a = await open_wire(p1)
        await a.handshake()
        b = await open_wire(p2)  # robot 2's port is free, but one connection is the cap
        await asyncio.wait_for(b.eof.wait(), 5.0)
        assert b.bytes_in == 0 and srv.rejected_over_cap == 1
        assert srv.ports[1].stats.accepted == 0 and srv.ports[0].writer is not None
        await a.close()
        await b.close()
        await until(lambda: not srv.connections, what="the first connection released")
        c = await open_wire(p2)
        try:
            await c.handshake()
            await c.until(lambda: c.sips() >= 2, "SIPs on robot 2")
            assert srv.ports[1].stats.accepted == 1
        finally:
            await c.close()


# --- packet size and the inter-byte timeout -------------------------------------------------------------------


def test_a_255_count_frame_is_dropped_and_counted_and_the_next_command_obeyed() -> None:
    s = open_session()
    body = bytes((Command.SIM_MESSAGE, ArgType.STR, 249)) + bytes(249) + b"\0"  # 253 bytes: count 255
    big = b"\xfa\xfb\xff" + body + checksum(body).to_bytes(2, "big")
    assert len(big) == 3 + 255
    before = s.framer.stats.bad_counts
    s.data_received(big + CommandPacket.build(Command.VEL, 150).encode())
    assert s.framer.stats.bad_counts == before + 1
    assert s.stats.bad_commands == 0 and s.world.drive.v_cmd[0] == pytest.approx(0.15)
    assert s.framer.pending == 0


def test_partial_frame_given_up_after_the_interbyte_timeout() -> None:
    wall = [100.0]
    s = open_session(wall=lambda: wall[0])
    vel = CommandPacket.build(Command.VEL, 200).encode()
    # a false header whose count would swallow what follows, then silence for 150 ms: the tick drops it
    s.data_received(b"\xfa\xfb\x40\x01\x02")
    s.tick(None)
    assert s.framer.pending > 0
    wall[0] += 0.15
    s.tick(None)
    assert s.framer.pending == 0 and s.stats.partial_frames_dropped == 1
    s.data_received(vel)
    assert s.world.drive.v_cmd[0] == pytest.approx(0.2)
    # a frame split with a short gap is kept, and so is one whose rest arrived (late) before the next tick:
    # the emulator's own stall is not the client's fault
    for gap in (0.05, 0.3):
        n = s.stats.commands
        s.data_received(vel[:4])
        wall[0] += gap
        s.data_received(vel[4:])
        s.tick(None)
        assert s.stats.commands == n + 1 and s.stats.partial_frames_dropped == 1


# --- SIM_EXIT and map loading behind flags -------------------------------------------------------------------------


async def test_sim_exit_only_with_the_flag() -> None:
    async with running(World.empty(1), speed=10.0) as srv:
        c = await open_wire(srv.endpoints[0].port)
        try:
            await c.handshake()
            await c.send(CommandPacket.build(Command.SIM_EXIT, 4).encode())
            await until(lambda: Command.SIM_EXIT in srv.ports[0].session.stats.ignored_numbers, what="ignored")
            await asyncio.sleep(0.3)  # 3 simulated seconds: past the 1.5 s of an allowed exit
            assert srv.exit_code is None
        finally:
            await c.close()
    async with running(World.empty(1), speed=10.0, allow_sim_exit=True) as srv:
        c = await open_wire(srv.endpoints[0].port)
        try:
            await c.handshake()
            await c.send(CommandPacket.build(Command.SIM_EXIT, 4).encode())
            assert await asyncio.wait_for(srv.run(), 10.0) == 4
        finally:
            await c.close()


def test_map_load_ignored_without_the_flag(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    s = open_session()
    mp = tmp_path / "box.map"
    mp.write_text("2D-Map\nLINES\n0 0 1000 0\nDATA\n")
    caplog.set_level(logging.INFO, "emulator.session")
    out = s.data_received(sim_ctrl(1, str(mp)))
    assert out == [] and Command.SIM_CTRL in s.stats.ignored_numbers and s.stats.map_loads_refused == 0
    assert "--allow-map-load" in caplog.text
    assert s.world.map is None


@pytest.mark.parametrize("op", [1, 2])
def test_map_load_refused_with_the_flag(op: int, tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    s = open_session(allow_map_load=True)
    caplog.set_level(logging.INFO, "emulator.session")
    mp = tmp_path / "box.map"
    mp.write_text("2D-Map\nLINES\n0 0 1000 0\nDATA\n")
    for name, why in ((str(mp), "cannot swap"), (str(tmp_path / "missing.map"), "cannot load")):
        got = frames_of(s.data_received(sim_ctrl(op, name)))
        assert got == [MapChanged(0, -1, name)]
        assert why in caplog.text
    assert s.stats.map_loads_refused == 2 and s.world.map is None
    s.data_received(CommandPacket.build(Command.VEL, 100).encode())  # the session carries on
    assert s.world.drive.v_cmd[0] == pytest.approx(0.1)


def test_cli_flags() -> None:
    args = build_parser().parse_args([])
    assert not args.allow_map_load and not args.allow_sim_exit and args.max_connections == 256
    args = build_parser().parse_args(["--allow-map-load", "--max-connections", "4"])
    assert args.allow_map_load and args.max_connections == 4


# --- bounded statistics and steps_late ------------------------------------------------------------------------------


async def test_sip_times_bounded_and_steps_late_logged(caplog: pytest.LogCaptureFixture) -> None:
    srv = EmulatorServer(World.empty(1), ServerConfig(port=0))
    st = srv.ports[0].stats
    assert st.sip_times.maxlen == SIP_TIMES_KEPT
    st.sip_times.extend(range(SIP_TIMES_KEPT + 10))
    assert len(st.sip_times) == SIP_TIMES_KEPT
    caplog.set_level(logging.WARNING, "emulator.server")
    srv.steps_late = 1
    srv._log_late(1.5)
    srv._log_late(2.0)  # within a second of the first: not logged again
    assert caplog.text.count("steps_late 1") == 1
    assert PacketType.MAP_CHANGED == 0x66
