"""Client-to-robot command packets: encoding and decoding of every argument kind (ARIA's ArRobotPacketSender.cpp,
ArCommands.h).

A command body is the command byte followed by an optional argument:

* none: nothing (``FA FB 03 cmd ck ck``);
* int: type ``3B`` (>= 0) or ``1B`` (< 0) and the u16 little-endian *magnitude* (sign and magnitude, ARIA's comInt);
* string: type ``2B``, u8 length, the characters, and one uncounted NUL, as ARIA's comStr sends;
* two bytes (VEL2, DIGOUT): ``hi << 8 | lo`` packed into a signed short and sent as an int (ARIA's com2Bytes);
* pose (SIM_SET_POSE): one ignored type byte and three s32 little-endian (MobileSim's EmulatePioneer.cc);
* int + u8 index (SIM_LRF_*), raw data (SIM_CTRL): an int followed by more bytes.

Decoding is what the robot side (the emulator) uses; it is driven by the argument-type byte, so it works for
command numbers it does not know, and keeps every byte so that ``encode(decode(b)) == b``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from arcos.constants import ArgKind, ArgType, Command, arg_kind
from arcos.errors import LocalProtocolError, RemoteProtocolError
from arcos.framing import encode_frame

__all__ = [
    "CommandPacket",
    "decode_command",
    "pack_two_bytes",
    "unpack_two_bytes",
]

_POSE = struct.Struct("<iii")


def pack_two_bytes(hi: int, lo: int) -> int:
    """VEL2/DIGOUT packing: (hi << 8 | lo) read as a signed short (ARIA's com2Bytes, ArRobotPacketSender.cpp).

    ``hi`` and ``lo`` are signed or unsigned bytes (-128..255); only their low 8 bits count.
    """
    for b in (hi, lo):
        if not -128 <= b <= 255:
            raise LocalProtocolError(f"byte value {b} out of range")
    v = ((hi & 0xFF) << 8) | (lo & 0xFF)
    return v - 0x10000 if v & 0x8000 else v


def unpack_two_bytes(value: int) -> tuple[int, int]:
    """Inverse of ``pack_two_bytes``: the signed short's (high, low) bytes as signed bytes."""
    v = value & 0xFFFF
    hi, lo = v >> 8, v & 0xFF
    return (hi - 256 if hi & 0x80 else hi, lo - 256 if lo & 0x80 else lo)


@dataclass(frozen=True, slots=True)
class CommandPacket:
    """One client command.

    ``value`` is the signed int argument (None when there is none); ``text`` the string argument's bytes;
    ``nul`` whether a string carries ARIA's trailing NUL; ``pose`` SIM_SET_POSE's (x mm, y mm, th deg);
    ``pose_type`` the ignored byte before the pose; ``extra`` any bytes after the argument (a laser index,
    SIM_CTRL data). ``negative_zero`` keeps a ``1B 00 00`` argument's type byte for byte-exact round trips.
    """

    command: int
    value: int | None = None
    text: bytes | None = None
    nul: bool = False
    pose: tuple[int, int, int] | None = None
    pose_type: int = ArgType.POSINT
    extra: bytes = b""
    negative_zero: bool = False

    def __post_init__(self) -> None:
        if not 0 <= self.command <= 255:
            raise LocalProtocolError(f"command number {self.command} is not a byte")
        kinds = sum(x is not None for x in (self.value, self.text, self.pose))
        if kinds > 1:
            raise LocalProtocolError("a command has at most one argument")
        if self.value is not None and not -0xFFFF <= self.value <= 0xFFFF:
            raise LocalProtocolError(f"int argument {self.value} does not fit a 16-bit magnitude")
        if self.text is not None and len(self.text) > 255:
            raise LocalProtocolError("string argument longer than 255 bytes")
        if self.pose is not None:
            if len(self.pose) != 3 or any(not -(2**31) <= p < 2**31 for p in self.pose):
                raise LocalProtocolError("SIM_SET_POSE takes three s32 values")
            if not 0 <= self.pose_type <= 255:
                raise LocalProtocolError("pose type byte out of range")
        if self.extra and kinds == 0:
            raise LocalProtocolError("extra bytes need an argument before them")

    # --- construction helpers -------------------------------------------------------------------------

    @classmethod
    def build(cls, command: Command, arg: int | str | bytes | None = None) -> CommandPacket:
        """A command with its argument checked against the command table (ARIA's ArCommands.h)."""
        kind = arg_kind(command)
        if arg is None:
            if kind in (ArgKind.NONE, ArgKind.OPTIONAL_INT, ArgKind.RAW):
                return cls(int(command))
            raise LocalProtocolError(f"{command.name} needs an argument ({kind.value})")
        if kind is ArgKind.NONE:
            raise LocalProtocolError(f"{command.name} takes no argument")
        if isinstance(arg, (str, bytes)):
            if kind is not ArgKind.STR:
                raise LocalProtocolError(f"{command.name} takes {kind.value}, not a string")
            text = arg.encode("latin-1") if isinstance(arg, str) else arg
            if len(text) > 199:  # ARIA: "200 - 1 byte for length"
                raise LocalProtocolError(f"string argument of {len(text)} bytes is longer than 199")
            return cls(int(command), text=text, nul=True)
        if kind in (ArgKind.STR, ArgKind.POSE):
            raise LocalProtocolError(f"{command.name} takes {kind.value}, not an int")
        if not -32768 <= arg <= 32767 and kind is not ArgKind.RAW:
            raise LocalProtocolError(f"{command.name} argument {arg} is outside -32768..32767")
        return cls(int(command), value=int(arg))

    @classmethod
    def two_bytes(cls, command: Command, hi: int, lo: int) -> CommandPacket:
        """VEL2 (hi = left, lo = right, units of Vel2Divisor) or DIGOUT (hi = mask, lo = values)."""
        if arg_kind(command) is not ArgKind.TWO_BYTES:
            raise LocalProtocolError(f"{command.name} does not take two bytes")
        return cls(int(command), value=pack_two_bytes(hi, lo))

    @classmethod
    def string_n(cls, command: Command, text: bytes | str) -> CommandPacket:
        """A string without the trailing NUL (ARIA comStrN)."""
        raw = text.encode("latin-1") if isinstance(text, str) else text
        return cls(int(command), text=raw, nul=False)

    @classmethod
    def sim_set_pose(cls, x_mm: int, y_mm: int, th_deg: int) -> CommandPacket:
        """SIM_SET_POSE: move the robot's true pose (mm, mm, deg)."""
        return cls(int(Command.SIM_SET_POSE), pose=(int(x_mm), int(y_mm), int(th_deg)))

    # --- views ----------------------------------------------------------------------------------------

    @property
    def name(self) -> str:
        try:
            return Command(self.command).name
        except ValueError:
            return f"CMD{self.command}"

    @property
    def has_arg(self) -> bool:
        return self.value is not None or self.text is not None or self.pose is not None

    def int_or(self, default: int) -> int:
        """The int argument, or ``default`` when there is none (e.g. OPEN / CLOSE without argument)."""
        return default if self.value is None else self.value

    @property
    def bytes_pair(self) -> tuple[int, int]:
        """VEL2/DIGOUT: the (high, low) signed bytes rebuilt from the signed short (ARIA's ArRobotPacketSender.cpp)."""
        if self.value is None:
            raise RemoteProtocolError(f"{self.name} has no two-byte argument")
        return unpack_two_bytes(self.value)

    # --- wire -----------------------------------------------------------------------------------------

    def body(self) -> bytes:
        """The frame body: command byte and argument."""
        out = bytearray((self.command,))
        if self.value is not None:
            neg = self.value < 0 or (self.value == 0 and self.negative_zero)
            out.append(ArgType.NEGINT if neg else ArgType.POSINT)
            out += abs(self.value).to_bytes(2, "little")
        elif self.text is not None:
            out.append(ArgType.STR)
            out.append(len(self.text))
            out += self.text
            if self.nul:
                out.append(0)
        elif self.pose is not None:
            out.append(self.pose_type)
            out += _POSE.pack(*self.pose)
        out += self.extra
        return bytes(out)

    def encode(self) -> bytes:
        """The whole frame (raises LocalProtocolError above the 200-byte payload limit)."""
        return encode_frame(self.body())


def decode_command(body: bytes) -> CommandPacket:
    """Decode a command frame body, driven by the argument-type byte (ARIA's ArRobotPacketSender.h).

    Raises RemoteProtocolError for an argument that cannot be read (unknown type byte, truncated value,
    string length past the end). SIM_SET_POSE's type byte is ignored, as in MobileSim.
    """
    if not body:
        raise RemoteProtocolError("empty command body")
    cmd = body[0]
    if len(body) == 1:
        return CommandPacket(cmd)
    if cmd == Command.SIM_SET_POSE:
        if len(body) < 14:
            raise RemoteProtocolError(f"SIM_SET_POSE needs 13 argument bytes, got {len(body) - 1}")
        pose = _POSE.unpack_from(body, 2)
        return CommandPacket(cmd, pose=(pose[0], pose[1], pose[2]), pose_type=body[1], extra=bytes(body[14:]))
    t = body[1]
    if t in (ArgType.POSINT, ArgType.NEGINT):
        if len(body) < 4:
            raise RemoteProtocolError(f"command {cmd}: int argument truncated")
        mag = body[2] | (body[3] << 8)
        neg = t == ArgType.NEGINT
        return CommandPacket(cmd, value=-mag if neg else mag, extra=bytes(body[4:]), negative_zero=neg and mag == 0)
    if t == ArgType.STR:
        if len(body) < 3:
            raise RemoteProtocolError(f"command {cmd}: string length missing")
        n = body[2]
        end = 3 + n
        if end > len(body):
            raise RemoteProtocolError(f"command {cmd}: string of {n} bytes runs past the packet")
        rest = body[end:]
        nul = rest[:1] == b"\x00"
        return CommandPacket(cmd, text=bytes(body[3:end]), nul=nul, extra=bytes(rest[1:] if nul else rest))
    raise RemoteProtocolError(f"command {cmd}: unknown argument type byte 0x{t:02X}")
