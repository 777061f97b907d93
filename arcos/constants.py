"""Wire constants of the ARCOS protocol: sync bytes, argument types, commands, robot packet types.

Numbers and argument kinds follow ARIA's ArRobotPacketSender.h (argument types), ArCommands.h (command table)
and Aria.cpp's getPacketTypeName (packet type names). Every wire code used anywhere in dcf2 is a member of one of
these enums.
"""

from __future__ import annotations

from enum import Enum, IntEnum

__all__ = [
    "HEADER",
    "MAX_FRAME_COUNT",
    "MAX_SEND_PAYLOAD",
    "ArgKind",
    "ArgType",
    "Command",
    "PacketType",
    "arg_kind",
]

HEADER = b"\xfa\xfb"  # sync bytes 1 and 2 (ARIA's ArRobotPacket.cpp)
MAX_SEND_PAYLOAD = 200  # ARIA's ArRobotPacketSender.cpp: payload bytes after the type/command byte, when sending
MAX_FRAME_COUNT = 255  # the count byte is one byte: accepted when receiving


class ArgType(IntEnum):
    """The argument-type byte that follows a command number (ARIA's ArRobotPacketSender.h)."""

    POSINT = 0x3B  # positive integer: u16 magnitude
    NEGINT = 0x1B  # negative integer: u16 magnitude, value = -magnitude (sign and magnitude)
    STR = 0x2B  # string: u8 length, characters (ARIA's comStr adds an uncounted NUL)


class ArgKind(Enum):
    """What argument a command takes (ARIA's ArCommands.h)."""

    NONE = "none"
    INT = "int"  # one signed int, sign and magnitude
    OPTIONAL_INT = "none/int"  # OPEN, CLOSE, STOP, SETO: ARIA sends int 1, the Manual and p2os send none
    STR = "str"
    TWO_BYTES = "2 bytes"  # VEL2, DIGOUT, PTUPOS: (hi << 8 | lo) packed into a signed short
    INT_AND_INDEX = "int + u8 index"  # SIM_LRF_*: an int then a u8 laser index (MobileSim's EmulatePioneer.cc)
    POSE = "3 x s32"  # SIM_SET_POSE: an ignored type byte, then three s32 (MobileSim's EmulatePioneer.cc)
    RAW = "variable"  # SIM_CTRL, SIM_MODEL_CONFIG: op-specific data


class Command(IntEnum):
    """Client-to-robot command numbers (ARIA's ArCommands.h, p2os's robot_params.hpp, the Manual)."""

    PULSE = 0  # also SYNC0 during the handshake
    OPEN = 1  # also SYNC1
    CLOSE = 2  # also SYNC2
    POLLING = 3
    ENABLE = 4
    SETA = 5
    SETV = 6
    SETO = 7
    MOVE = 8
    ROTATE = 9
    SETRV = 10
    VEL = 11
    HEAD = 12
    DHEAD = 13
    DROTATE = 14
    SAY = 15
    JOYINFO = 17
    CONFIG = 18
    ENCODER = 19
    SETRVDIR = 20
    RVEL = 21
    DCHEAD = 22
    SETRA = 23
    SHUTDOWN = 25
    IMUREQUEST = 26
    SONAR = 28
    STOP = 29
    DIGOUT = 30
    TIMER = 31
    VEL2 = 32
    GRIPPER = 33
    KICK = 34
    ADSEL = 35
    GRIPPERVAL = 36
    GRIPPERPACREQUEST = 37
    GYROCALCW = 38
    GYROCALCCW = 39
    IOREQUEST = 40
    PTUPOS = 41
    TTY2 = 42
    GETAUX = 43
    BUMPSTALL = 44
    TCM2 = 45
    JOYDRIVE = 47
    SONARCYCLE = 48
    MOVINGBLINK = 49
    HOSTBAUD = 50
    AUX1BAUD = 51
    AUX2BAUD = 52
    AUX3BAUD = 53
    ESTOP = 55
    ESTALL = 56
    GYRO = 58
    TTY4 = 60
    GETAUX3 = 61
    BATTERYINFO = 62  # also the deprecated OLDSIM_EXIT: never exit on it (ARIA's ArCommands.h)
    LOADWORLD = 63
    STEP = 64
    CALCOMP = 65
    TTY3 = 66
    GETAUX2 = 67
    CHARGE = 68
    RESETSIMTOORIGIN = 69
    ARM_INFO = 70
    ARM_STATUS = 71
    ARM_INIT = 72
    ARM_CHECK = 73
    ARM_POWER = 74
    ARM_HOME = 75
    ARM_PARK = 76
    ARM_POS = 77
    ARM_SPEED = 78
    ARM_STOP = 79
    ARM_AUTOPARK = 80
    ARM_GRIPPARK = 81
    ROTKP = 82
    ROTKV = 83
    ROTKI = 84
    TRANSKP = 85
    TRANSKV = 86
    TRANSKI = 87
    REVCOUNT = 88
    DRIFTFACTOR = 89
    SOUND = 90
    PLAYLIST = 91
    SOUNDTOG = 92
    TICKSMM = 93
    POWER_PC = 95
    POWER_LRF = 96
    POWER_5V = 97
    POWER_12V = 98
    LATVEL = 110
    LATACCEL = 113
    RECENTERWHEELS = 120
    ACCELINFO = 123
    TORQUEINFO = 124
    POWER_AUX_PC = 125
    POWER_TOUCHSCREEN = 126
    POWER_PTZ = 127
    POWER_AUDIO = 128
    POWER_LRF2 = 129
    HEADINGINFO = 149
    ROTVEL_CLOSEDLOOP_ENABLE = 150
    SRECORD = 210
    MARCDEBUG = 211
    WHEEL_LIGHT = 212
    ABSOLUTE_MAXES = 213
    SAFETY_STATE_INFO = 214
    SAFETY_SET_STATE = 215
    SAFETY_DISABLE_POWER_OFF_TIMER = 216
    SAFETY_ZONE_ACTIVE = 217
    WHEELINFO_REQUEST = 218
    MARC_CONFIG_SET = 219
    MARC_CONFIG_GET = 220
    SIM_SET_POSE = 224
    SIM_RESET = 225
    SIM_MODEL_CONFIG = 226
    SIM_LRF_ENABLE = 230
    SIM_LRF_SET_FOV_START = 231
    SIM_LRF_SET_FOV_END = 232
    SIM_LRF_SET_RES = 233
    SIM_CTRL = 236
    SIM_STAT = 237
    SIM_MESSAGE = 238
    SIM_EXIT = 239
    BATTEST = 250
    DIGTEMPTEST = 251
    SPOOFANALOGTEMP = 252
    POWERONLIKE_RESET = 253
    MAINTENANCE = 255


_NONE = frozenset({
    Command.PULSE, Command.DROTATE, Command.KICK, Command.ESTOP, Command.LOADWORLD, Command.STEP,
    Command.RESETSIMTOORIGIN, Command.RECENTERWHEELS, Command.SIM_RESET, Command.POWERONLIKE_RESET,
    Command.MAINTENANCE,
})
_OPTIONAL_INT = frozenset({Command.OPEN, Command.CLOSE, Command.STOP, Command.SETO})
_STR = frozenset({Command.POLLING, Command.SAY, Command.TTY2, Command.TTY4, Command.TTY3, Command.SIM_MESSAGE})
_TWO_BYTES = frozenset({Command.DIGOUT, Command.VEL2, Command.PTUPOS})
_INT_AND_INDEX = frozenset({
    Command.SIM_LRF_ENABLE, Command.SIM_LRF_SET_FOV_START, Command.SIM_LRF_SET_FOV_END, Command.SIM_LRF_SET_RES,
})
_RAW = frozenset({Command.SIM_CTRL, Command.SIM_MODEL_CONFIG})


def arg_kind(command: Command) -> ArgKind:
    """The argument kind of a command (ARIA's ArCommands.h); every other command takes one int."""
    if command in _NONE:
        return ArgKind.NONE
    if command in _OPTIONAL_INT:
        return ArgKind.OPTIONAL_INT
    if command in _STR:
        return ArgKind.STR
    if command in _TWO_BYTES:
        return ArgKind.TWO_BYTES
    if command in _INT_AND_INDEX:
        return ArgKind.INT_AND_INDEX
    if command is Command.SIM_SET_POSE:
        return ArgKind.POSE
    if command in _RAW:
        return ArgKind.RAW
    return ArgKind.INT


class PacketType(IntEnum):
    """Robot-to-client packet types (ARIA's Aria.cpp, getPacketTypeName)."""

    SYNC0 = 0x00
    SYNC1 = 0x01
    SYNC2 = 0x02
    CONFIG = 0x20
    SIP_STOPPED = 0x32
    SIP_MOVING = 0x33
    LASER = 0x60
    LASER_EXTENDED = 0x61
    SIMSTAT = 0x62
    SIMINFO = 0x63
    MAP_CHANGED = 0x66
    ACCELEROMETER = 0x7B
    TORQUE = 0x7C
    ENCODER = 0x90
    HEADING = 0x95
    GYRO = 0x98
    SEEKUR_IMU = 0x9A
    ARM_STATUS = 0xA0
    ARM_INFO = 0xA1
    AUX1_SERIAL = 0xB0
    AUX2_SERIAL = 0xB8
    COMPASS = 0xC0
    AUX3_SERIAL = 0xC8
    MARC_DEBUG = 0xD3
    ABSOLUTE_MAXES = 0xD5
    WHEEL_INFO = 0xDA
    GRIPPER = 0xE0
    IO = 0xF0
    JOYSTICK = 0xF8
    BATTERY_INFO = 0xFA
    RESET_NOTICE_DATA = 0xFE
    RESET_NOTICE = 0xFF

    @staticmethod
    def is_sip_class(ptype: int) -> bool:
        """ARIA counts any 0x3X packet as the cycle's SIP (ArRobot.cpp)."""
        return (ptype & 0xF0) == 0x30
