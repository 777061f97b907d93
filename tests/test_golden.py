"""Golden vectors, byte for byte: command frames with the checksums ARIA's ArRobotPacket.cpp computes, and a
worked SIP example as ARIA's ArRobot.cpp (processMotorPacket) reads it."""

from __future__ import annotations

import pytest

from arcos.codec import decode_robot_packet, decode_robot_packet_construct, encode_robot_packet
from arcos.commands import CommandPacket, decode_command
from arcos.constants import Command
from arcos.framing import Framer, encode_frame
from arcos.packets import Sip, SonarReading, SyncReply


def h(s: str) -> bytes:
    return bytes.fromhex(s)


# (packet, its frame with the checksum of ARIA's ArRobotPacket.cpp)
COMMAND_VECTORS: list[tuple[CommandPacket, str]] = [
    (CommandPacket.build(Command.PULSE), "FA FB 03 00 00 00"),
    (CommandPacket.build(Command.OPEN), "FA FB 03 01 00 01"),
    (CommandPacket.build(Command.CLOSE), "FA FB 03 02 00 02"),
    (CommandPacket.build(Command.OPEN, 1), "FA FB 06 01 3B 01 00 02 3B"),
    (CommandPacket.build(Command.CLOSE, 1), "FA FB 06 02 3B 01 00 03 3B"),
    (CommandPacket.build(Command.ENABLE, 1), "FA FB 06 04 3B 01 00 05 3B"),
    (CommandPacket.build(Command.SONAR, 1), "FA FB 06 1C 3B 01 00 1D 3B"),
    (CommandPacket.build(Command.CONFIG, 1), "FA FB 06 12 3B 01 00 13 3B"),
    (CommandPacket.build(Command.VEL, 200), "FA FB 06 0B 3B C8 00 D3 3B"),
    (CommandPacket.build(Command.VEL, -200), "FA FB 06 0B 1B C8 00 D3 1B"),
    (CommandPacket.build(Command.RVEL, -15), "FA FB 06 15 1B 0F 00 24 1B"),
    (CommandPacket.build(Command.SETA, -300), "FA FB 06 05 1B 2C 01 31 1C"),
    (CommandPacket.build(Command.HEAD, 90), "FA FB 06 0C 3B 5A 00 66 3B"),
    (CommandPacket.two_bytes(Command.VEL2, 10, -10), "FA FB 06 20 3B F6 0A 16 45"),
    (CommandPacket.build(Command.SIM_MESSAGE, "Hello"), "FA FB 0B EE 2B 05 48 65 6C 6C 6F 00 C5 4E"),
    (CommandPacket.string_n(Command.POLLING, "ab"), "FA FB 07 03 2B 02 61 62 05 EE"),
    (CommandPacket.build(Command.SIM_STAT, 2), "FA FB 06 ED 3B 02 00 EF 3B"),
    (CommandPacket.sim_set_pose(1000, -500, 90), "FA FB 10 E0 3B E8 03 00 00 0C FE FF FF 5A 00 00 00 2F 3B"),
    (CommandPacket.build(Command.SIM_RESET), "FA FB 03 E1 00 E1"),
]

SYNC2_REPLY = (
    SyncReply(2, "MobileSim", "Pioneer", "p3dx"),
    "FA FB 1A 02 4D 6F 62 69 6C 65 53 69 6D 00 50 69 6F 6E 65 65 72 00 70 33 64 78 00 93 45",
)

# A worked SIP example (fields as ARIA's ArRobot.cpp processMotorPacket reads them): x = 1000 mm (raw 2061),
# y = -200 mm (raw 0xFE64), th 1023, L = R = 100, 13.0 V, flags 0x001F, sonar #3 = 1234 mm and #4 = 5000 mm,
# DIGIN/DIGOUT 0xFF, temperature -127.
SIP_EXAMPLE = (
    Sip(
        x=2061, y=0xFE64, th=1023, left_vel=100, right_vel=100, battery=130, stall_bumpers=0, control=0,
        flags=0x001F, compass=0, sonar=(SonarReading(3, 1234), SonarReading(4, 5000)),
        grip_state=0, an_port=0, analog=0, digin=0xFF, digout=0xFF, battery_x10=130, charge_state=0,
        rot_vel=0, fault_flags=0, lat_vel=0, temperature=-127, state_of_charge=0,
    ),
    "FA FB 2C 32 0D 08 64 FE FF 03 64 00 64 00 82 00 00 00 00 1F 00 00 02 03 D2 04 04 88 13 00 00 00 FF FF 82 00 "
    "00 00 00 00 00 00 00 81 00 6E 26",
)


def feed_three_ways(frame: bytes) -> None:
    """Whole, one byte at a time, and with trailing junk: the framer yields the same single body."""
    body = frame[3:-2]
    assert Framer().feed(frame) == [body]
    f = Framer()
    got: list[bytes] = []
    for b in frame:
        got += f.feed(bytes((b,)))
    assert got == [body]
    f = Framer()
    assert f.feed(frame + b"\x01\xfa\x99junk\xfa") == [body]
    assert f.stats.bad_checksums == 0


@pytest.mark.parametrize(("packet", "wire"), COMMAND_VECTORS, ids=[p.name + str(p.value) for p, _ in COMMAND_VECTORS])
def test_command_vectors(packet: CommandPacket, wire: str) -> None:
    frame = h(wire)
    assert packet.encode() == frame
    assert decode_command(frame[3:-2]) == packet
    feed_three_ways(frame)


def test_sync2_reply_vector() -> None:
    packet, wire = SYNC2_REPLY
    frame = h(wire)
    assert encode_frame(encode_robot_packet(packet)) == frame
    assert decode_robot_packet(frame[3:-2]) == packet
    feed_three_ways(frame)


def test_sip_vector() -> None:
    packet, wire = SIP_EXAMPLE
    frame = h(wire)
    assert encode_frame(encode_robot_packet(packet)) == frame
    assert decode_robot_packet(frame[3:-2]) == packet
    assert decode_robot_packet_construct(frame[3:-2]) == packet
    assert len(frame) == 3 + 0x2C
    feed_three_ways(frame)


def test_two_bytes_round_trip_through_negative_short() -> None:
    # High byte with bit 7 set: the short is negative, so ARIA sends type 1B: sign and magnitude, not two's
    # complement (ARIA's ArRobotPacketSender.cpp).
    p = CommandPacket.two_bytes(Command.VEL2, -10, 10)
    frame = p.encode()
    assert frame[4] == 0x1B
    assert decode_command(frame[3:-2]).bytes_pair == (-10, 10)


def test_optional_open_close_argument() -> None:
    for cmd in (Command.OPEN, Command.CLOSE):
        assert decode_command(CommandPacket.build(cmd).body()).int_or(1) == 1
        assert decode_command(CommandPacket.build(cmd, 1).body()).value == 1
