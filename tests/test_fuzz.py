"""Bad input: the framer, the command decoder and the emulator's robot side fed random and mutated bytes.

Sans-IO first (hypothesis, no sockets): no exception escapes, the buffers stay bounded, and the valid packets
that follow the garbage are still served. Then on the wire (a real EmulatorServer on port 0): ARIA's ``WMS2\\r``
before the sync, packets split at every byte boundary, bad checksums in a run, counts of 0 and 255, unknown
commands and wrongly typed arguments are each dropped and counted while the connection carries on.
"""

from __future__ import annotations

import contextlib
import itertools
import math
from collections.abc import AsyncIterator

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from arcos.checksum import checksum
from arcos.codec import decode_robot_packet
from arcos.commands import CommandPacket, decode_command
from arcos.constants import ArgType, Command, PacketType
from arcos.errors import ArcosError
from arcos.framing import Framer, encode_frame
from arcos.packets import SyncReply
from emulator.server import EmulatorServer, ServerConfig
from emulator.session import RobotSession
from emulator.world import World
from tests.wire_helpers import Wire, open_wire

MAX_FRAME = 3 + 255  # the largest frame the one-byte count allows
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# --- strategies -------------------------------------------------------------------------------------------

_VALID_BODIES = [
    CommandPacket(0).body(), CommandPacket(1).body(), CommandPacket(2).body(),
    CommandPacket.build(Command.OPEN, 1).body(), CommandPacket.build(Command.ENABLE, 1).body(),
    CommandPacket.build(Command.VEL, 200).body(), CommandPacket.build(Command.VEL, -200).body(),
    CommandPacket.build(Command.RVEL, -15).body(), CommandPacket.build(Command.SETA, -300).body(),
    CommandPacket.build(Command.SIM_MESSAGE, "Hello").body(), CommandPacket.sim_set_pose(1000, -500, 90).body(),
    CommandPacket.build(Command.SIM_STAT, 2).body(), CommandPacket.build(Command.CONFIG, 1).body(),
]


def _corrupt(frame: bytes, at: int, xor: int) -> bytes:
    """``frame`` with one byte at or after offset 3 (body or checksum) changed: its checksum cannot match."""
    i = 3 + at % (len(frame) - 3)
    b = bytearray(frame)
    b[i] ^= xor
    return bytes(b)


def _bad_frame(pieces: tuple[int, int, int]) -> bytes:
    k, at, xor = pieces
    return _corrupt(encode_frame(_VALID_BODIES[k % len(_VALID_BODIES)]), at, xor)


_junk_piece = st.one_of(
    st.binary(max_size=64),  # plain noise
    st.just(b"WMS2\r"),  # ARIA's serial wake-up
    st.just(b"\xfa"), st.just(b"\xfa\xfb"),  # lone / bare headers
    st.builds(lambda n, rest: b"\xfa\xfb" + bytes((n,)) + rest, st.integers(0, 255), st.binary(max_size=40)),
    st.tuples(st.integers(0, 99), st.integers(0, 999), st.integers(1, 255)).map(_bad_frame),  # bad checksums
    st.builds(lambda k, cut: encode_frame(_VALID_BODIES[k % len(_VALID_BODIES)])[:cut],  # truncated frames
              st.integers(0, 99), st.integers(0, 8)),
)
# garbage that, by construction, is almost never a valid frame (checked with a reference framer below)
garbage = st.lists(_junk_piece, max_size=12).map(b"".join)

# any frame with a good checksum: random command byte and payload, including typed arguments of every kind
_any_arg = st.one_of(
    st.just(b""),
    st.binary(max_size=200),
    st.builds(lambda t, m: bytes((t,)) + m.to_bytes(2, "little"),
              st.sampled_from([ArgType.POSINT, ArgType.NEGINT, 0x00, 0xFF]), st.integers(0, 0xFFFF)),
    st.builds(lambda n, s: bytes((ArgType.STR, n)) + s, st.integers(0, 255), st.binary(max_size=60)),
)
valid_frame = st.builds(lambda c, a: encode_frame(bytes((c,)) + a), st.integers(0, 255), _any_arg)


def chunked(data: bytes, cuts: list[int]) -> list[bytes]:
    """``data`` split at the given offsets (taken modulo its length)."""
    if not data:
        return [data]
    at = sorted({c % len(data) for c in cuts} | {0, len(data)})
    return [data[a:b] for a, b in itertools.pairwise(at)]


def frames_in(data: bytes) -> int:
    f = Framer()
    f.feed(data)
    return f.stats.frames


# --- framer ----------------------------------------------------------------------------------------------


@FUZZ
@given(st.lists(st.one_of(garbage, valid_frame, st.binary(max_size=300)), max_size=20), st.lists(st.integers()))
def test_framer_never_raises_accounts_for_every_byte_and_stays_bounded(parts: list[bytes], cuts: list[int]) -> None:
    data = b"".join(parts)
    f = Framer()
    out: list[bytes] = []
    for chunk in chunked(data, cuts):
        out += f.feed(chunk)
        assert f.pending < MAX_FRAME  # never more than one incomplete maximal frame
    framed = sum(len(b) + 5 for b in out)
    assert f.stats.garbage_bytes + framed + f.pending == len(data)
    assert f.stats.frames == len(out)
    for body in out:
        assert 1 <= len(body) <= 253


@FUZZ
@given(garbage, st.lists(st.sampled_from(_VALID_BODIES), min_size=1, max_size=6), st.lists(st.integers()))
def test_framer_finds_every_valid_frame_after_garbage(junk: bytes, bodies: list[bytes], cuts: list[int]) -> None:
    assume(frames_in(junk) == 0)
    f = Framer()
    out = f.feed(junk)
    for chunk in chunked(b"".join(encode_frame(b) for b in bodies), cuts):
        out += f.feed(chunk)
    assert out == bodies


# --- command decoder ---------------------------------------------------------------------------------------


@FUZZ
@given(st.binary(min_size=1, max_size=253))
def test_decode_command_raises_only_protocol_errors_and_round_trips(body: bytes) -> None:
    try:
        cmd = decode_command(body)
    except ArcosError:
        return
    assert cmd.body() == body


# --- the robot side, sans-IO --------------------------------------------------------------------------------


def _feed(session: RobotSession, data: bytes, cuts: list[int], tick_every: int = 3) -> list[bytes]:
    """Feed ``data`` in chunks, ticking (a SIP period, the world stepped) between some of them."""
    out: list[bytes] = []
    for k, chunk in enumerate(chunked(data, cuts)):
        out += session.data_received(chunk)
        assert session.framer.pending < MAX_FRAME
        if k % tick_every == tick_every - 1:
            session.world.step(0.1)
            out += session.tick(None)
        if session.closed:  # the server ends the connection on CLOSE
            break
    return out


def _types(frames: list[bytes]) -> list[int]:
    return [Framer().feed(f)[0][0] for f in frames]


def _bounded(session: RobotSession) -> None:
    assert session.framer.pending < MAX_FRAME
    assert len(session.stats.ignored_numbers) <= 256
    assert session.sync.data_to_send() == []
    x, y, th = session.world.pose(0)
    assert all(math.isfinite(q) for q in (x, y, th))


@FUZZ
@given(garbage, st.lists(st.integers()))
def test_session_handshake_served_after_garbage(junk: bytes, cuts: list[int]) -> None:
    assume(frames_in(junk) == 0)
    session = RobotSession(World.empty(1), 0)
    session.connection_made()
    _feed(session, junk, cuts)
    _bounded(session)
    replies: list[bytes] = []
    for k in range(3):
        replies += session.data_received(CommandPacket(k).encode())
    assert _types(replies) == [0, 1, 2]
    reply = decode_robot_packet(Framer().feed(replies[-1])[0])
    assert isinstance(reply, SyncReply) and reply.name == "dcf2-emulator"
    session.data_received(CommandPacket.build(Command.OPEN, 1).encode())
    assert _types(session.tick(None)) == [PacketType.SIP_STOPPED]


def _open_session() -> RobotSession:
    session = RobotSession(World.empty(1), 0)
    session.connection_made()
    for k in range(3):
        session.data_received(CommandPacket(k).encode())
    session.data_received(CommandPacket.build(Command.OPEN, 1).encode()
                          + CommandPacket.build(Command.ENABLE, 1).encode())
    assert session.open
    return session


@FUZZ
@given(garbage, st.integers(-1500, 1500), st.lists(st.integers()))
def test_open_session_obeys_vel_after_garbage(junk: bytes, mm_s: int, cuts: list[int]) -> None:
    assume(frames_in(junk) == 0)
    session = _open_session()
    before = session.stats.commands
    _feed(session, junk, cuts)
    _bounded(session)
    assert session.stats.commands == before  # garbage never reaches the robot
    session.data_received(CommandPacket.build(Command.VEL, mm_s).encode())
    assert session.world.drive.v_cmd[0] == pytest.approx(mm_s / 1000.0)
    assert _types(session.tick(None)) == [PacketType.SIP_STOPPED]


@FUZZ
@given(st.lists(st.one_of(valid_frame, garbage), max_size=25), st.lists(st.integers()))
def test_open_session_survives_any_valid_frames(parts: list[bytes], cuts: list[int]) -> None:
    """Unknown commands, wrongly typed and truncated arguments, counts up to 255, mixed with garbage."""
    session = _open_session()
    _feed(session, b"".join(parts), cuts)
    _bounded(session)
    st_ = session.stats
    assert st_.commands + st_.bad_commands <= session.framer.stats.frames + 5  # +5: handshake, OPEN, ENABLE
    if session.closed:
        return  # a CLOSE arrived: the server would end the connection here
    # whatever the frames did (ESTOP, ENABLE 0, HEAD, MOVE, SETV 0 ...), a client can take the robot back
    session.data_received(CommandPacket.build(Command.OPEN, 1).encode()
                          + CommandPacket.build(Command.ENABLE, 1).encode())
    for _ in range(10):  # 1 s: long enough for an ESTOP to finish
        session.world.step(0.1)
        session.tick(None)
    session.data_received(CommandPacket.build(Command.STOP).encode()
                          + CommandPacket.build(Command.VEL, 250).encode())
    assert session.open
    assert session.world.drive.v_cmd[0] == pytest.approx(0.25)


# --- on the wire ---------------------------------------------------------------------------------------------


@contextlib.asynccontextmanager
async def wire() -> AsyncIterator[tuple[EmulatorServer, Wire]]:
    world = World.empty(1)
    async with EmulatorServer(world, ServerConfig(port=0)) as srv:
        c = await open_wire(srv.endpoints[0].port)
        try:
            yield srv, c
        finally:
            await c.close()


def vel(mm_s: int) -> bytes:
    return CommandPacket.build(Command.VEL, mm_s).encode()


async def test_wire_wms2_before_sync() -> None:
    async with wire() as (srv, c):
        await c.send(b"WMS2\r")
        await c.handshake()
        s = srv.ports[0].session
        assert s.framer.stats.garbage_bytes >= 5
        assert s.stats.sessions == 1


async def test_wire_packets_split_at_every_byte_boundary() -> None:
    async with wire() as (srv, c):
        for k in range(3):  # the handshake one byte at a time
            n = c.types.count(k)
            for b in CommandPacket(k).encode():
                await c.send(bytes((b,)), sleep=0.002)
            await c.until(lambda k=k, n=n: c.types.count(k) > n, f"SYNC{k}")  # type: ignore[misc]
        await c.send(CommandPacket.build(Command.OPEN, 1).encode() + CommandPacket.build(Command.ENABLE, 1).encode())
        s = srv.ports[0].session
        frame = vel(321)
        for cut in range(1, len(frame)):
            n = s.stats.commands
            await c.send(frame[:cut], sleep=0.003)
            await c.send(frame[cut:])
            await c.until(lambda n=n: s.stats.commands > n, f"VEL split at {cut}")  # type: ignore[misc]
        assert s.world.drive.v_cmd[0] == pytest.approx(0.321)
        assert s.framer.stats.dropped == 0


async def test_wire_bad_checksums_counts_unknown_commands_and_wrong_types_are_dropped() -> None:
    async with wire() as (srv, c):
        await c.handshake()
        s, fs = srv.ports[0].session, srv.ports[0].session.framer.stats
        drive = s.world.drive
        # a bad checksum in the middle of a run: the frames around it are served
        n, bad = s.stats.commands, fs.bad_checksums
        await c.send(vel(100) + _corrupt(vel(999), 5, 0x40) + vel(120))
        await c.until(lambda: s.stats.commands >= n + 2, "the two good VELs")
        assert fs.bad_checksums == bad + 1 and drive.v_cmd[0] == pytest.approx(0.12)
        # counts of 0 and 255 (255 > MobileSim's 204, even with a matching checksum)
        big = bytes((Command.SIM_MESSAGE, ArgType.STR, 250)) + bytes(250) + b"\x00"
        c255 = b"\xfa\xfb\xff" + big + checksum(big).to_bytes(2, "big")
        counts = fs.bad_counts
        await c.send(b"\xfa\xfb\x00\x00\x00" + c255 + vel(140))
        await c.until(lambda: drive.v_cmd[0] == pytest.approx(0.14), "VEL after counts 0 and 255")
        assert fs.bad_counts >= counts + 2
        # unknown command numbers: ignored, counted, named once
        ign = s.stats.ignored_commands
        await c.send(encode_frame(bytes((200,))) + encode_frame(bytes((77, ArgType.POSINT, 1, 0))) + vel(160))
        await c.until(lambda: drive.v_cmd[0] == pytest.approx(0.16), "VEL after unknown commands")
        assert s.stats.ignored_commands == ign + 2 and {200, 77} <= s.stats.ignored_numbers
        # wrongly typed arguments: a string for VEL, an int for SIM_MESSAGE, an unknown type byte, a truncated int
        badc = s.stats.bad_commands
        await c.send(encode_frame(bytes((Command.VEL, ArgType.STR, 2)) + b"hi")
                     + encode_frame(bytes((Command.SIM_MESSAGE, ArgType.POSINT, 5, 0)))
                     + encode_frame(bytes((Command.VEL, 0x77, 1, 0)))
                     + encode_frame(bytes((Command.VEL, ArgType.POSINT, 1))))
        await c.until(lambda: s.stats.bad_commands >= badc + 4, "four bad commands counted")
        assert drive.v_cmd[0] == pytest.approx(0.16)
        # and the connection carries on: SIPs keep coming and a VEL is obeyed
        sips = c.sips()
        await c.send(vel(180))
        await c.until(lambda: c.sips() >= sips + 3, "SIPs after all that")
        assert drive.v_cmd[0] == pytest.approx(0.18)
        assert srv.ports[0].writer is not None and not c.task.done()
