"""Robot-to-client packets as frozen dataclasses (ARIA's ArRobot.cpp, MobileSim's EmulatePioneer.cc).

Values are kept in robot units exactly as on the wire; ``arcos.units`` converts them to SI. Optional trailing
fields (SIP: ARIA's ArRobot.cpp processMotorPacket; CONFIG: ARIA's ArRobotConfigPacketReader.cpp) are ``None``
when the packet ended before them; once one is ``None`` every later one must be too, which construction checks.
``extra`` keeps any bytes past the last known field so that decoding and re-encoding gives back the same bytes.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from arcos.constants import PacketType
from arcos.errors import LocalProtocolError

__all__ = [
    "CONFIG_FIELDS",
    "SIP_OPTIONAL_FIELDS",
    "ConfigPacket",
    "EncoderPacket",
    "ExtendedLaserPacket",
    "IoPacket",
    "LaserPacket",
    "MapChanged",
    "RawPacket",
    "RobotPacket",
    "SimDevice",
    "SimInfo",
    "SimStat",
    "Sip",
    "SonarReading",
    "StallBumperBits",
    "SyncReply",
]


def _check_positional(obj: object, names: tuple[str, ...]) -> None:
    seen_none = False
    for n in names:
        v = getattr(obj, n)
        if v is None:
            seen_none = True
        elif seen_none:
            raise LocalProtocolError(f"{type(obj).__name__}.{n} is set after a missing field (the optional fields are "
                                     "positional)")


@dataclass(frozen=True, slots=True)
class SyncReply:
    """Reply to SYNC0/1/2 (ARIA's ArRobot.cpp, asyncConnectHandler): types 0 and 1 are bare echoes; SYNC2
    carries name, class, subclass."""

    seq: int
    name: str | None = None
    robot_class: str | None = None
    subtype: str | None = None

    def __post_init__(self) -> None:
        if self.seq not in (0, 1, 2):
            raise LocalProtocolError(f"sync reply number {self.seq} is not 0, 1 or 2")
        if self.seq != 2 and self.name is not None:
            raise LocalProtocolError("only the SYNC2 reply carries names")
        _check_positional(self, ("name", "robot_class", "subtype"))

    @property
    def ptype(self) -> int:
        return self.seq


@dataclass(frozen=True, slots=True)
class SonarReading:
    """One (number, range) pair of the SIP sonar block, range in sonar units (mm for a Pioneer)."""

    number: int
    range: int


# Optional SIP fields after the sonar block, in wire order with their struct formats (ARIA's ArRobot.cpp).
SIP_OPTIONAL_FIELDS: tuple[tuple[str, str], ...] = (
    ("grip_state", "B"),
    ("an_port", "B"),
    ("analog", "B"),
    ("digin", "B"),
    ("digout", "B"),
    ("battery_x10", "H"),
    ("charge_state", "B"),
    ("rot_vel", "h"),
    ("fault_flags", "H"),
    ("lat_vel", "h"),
    ("temperature", "b"),
    ("state_of_charge", "B"),
    ("uc_time", "I"),
    ("flags3", "I"),
)
_SIP_OPTIONAL_NAMES = tuple(n for n, _ in SIP_OPTIONAL_FIELDS)


class StallBumperBits:
    """The SIP's STALL AND BUMPERS word read as ARIA reads it (ArRobot.h): bit 0 left wheel stalled, bit 8 right
    wheel stalled, bits 1-7 rear and 9-15 front bumper segments. Shared by ``Sip`` and the client's state."""

    __slots__ = ()
    stall_bumpers: int

    @property
    def left_stalled(self) -> bool:
        return bool(self.stall_bumpers & 0x0001)

    @property
    def right_stalled(self) -> bool:
        return bool(self.stall_bumpers & 0x0100)

    @property
    def stalled(self) -> bool:
        return bool(self.stall_bumpers & 0x0101)

    @property
    def front_bumpers(self) -> int:
        """Bits 9-15: front bumper segments (ARIA: high byte)."""
        return (self.stall_bumpers >> 9) & 0x7F

    @property
    def rear_bumpers(self) -> int:
        """Bits 1-7: rear bumper segments (ARIA: low byte)."""
        return (self.stall_bumpers >> 1) & 0x7F


@dataclass(frozen=True, slots=True)
class Sip(StallBumperBits):
    """Standard motor SIP, type 0x32 (stopped) or 0x33 (moving) (ARIA's ArRobot.cpp, processMotorPacket). Raw
    robot units.

    ``x``/``y`` are the u16 position counters as sent (ARIA uses the low 15 bits), ``th`` the heading in
    2π/4096 units, ``left_vel``/``right_vel`` wheel velocities, ``battery`` decivolts, ``stall_bumpers`` the
    stall word (bit 0 left, bit 8 right), ``flags`` the FLAGS word (bit 0 motors, bits 1-4 sonar arrays).
    ``rot_vel`` is in 0.1 deg/s.
    """

    x: int
    y: int
    th: int
    left_vel: int
    right_vel: int
    battery: int
    stall_bumpers: int
    control: int
    flags: int
    compass: int
    sonar: tuple[SonarReading, ...] = ()
    grip_state: int | None = None
    an_port: int | None = None
    analog: int | None = None
    digin: int | None = None
    digout: int | None = None
    battery_x10: int | None = None
    charge_state: int | None = None
    rot_vel: int | None = None
    fault_flags: int | None = None
    lat_vel: int | None = None
    temperature: int | None = None
    state_of_charge: int | None = None
    uc_time: int | None = None
    flags3: int | None = None
    ptype: int = PacketType.SIP_STOPPED
    extra: bytes = b""

    def __post_init__(self) -> None:
        if not PacketType.is_sip_class(self.ptype):
            raise LocalProtocolError(f"SIP type 0x{self.ptype:02X} is not 0x3X")
        if len(self.sonar) > 255:
            raise LocalProtocolError("more than 255 sonar readings")
        _check_positional(self, _SIP_OPTIONAL_NAMES)

    @property
    def motors_enabled(self) -> bool:
        return bool(self.flags & 0x0001)

    @property
    def sonar_enabled(self) -> bool:
        return bool(self.flags & 0x001E)



# CONFIG fields in wire order (ARIA's ArRobotConfigPacketReader.cpp): (name, kind) with kind "str" or a struct format.
CONFIG_FIELDS: tuple[tuple[str, str], ...] = (
    ("robot_type", "str"), ("subtype", "str"), ("serial_number", "str"), ("four_mots", "B"),
    ("rot_vel_top", "H"), ("trans_vel_top", "H"), ("rot_accel_top", "H"), ("trans_accel_top", "H"),
    ("pwm_max", "H"), ("name", "str"), ("sip_cycle", "B"), ("host_baud", "B"), ("aux1_baud", "B"),
    ("has_gripper", "H"), ("front_sonar", "H"), ("rear_sonar", "B"), ("low_battery", "H"),
    ("rev_count", "H"), ("watchdog", "H"), ("normal_mpacs", "B"), ("stall_val", "H"), ("stall_count", "H"),
    ("joy_vel", "H"), ("joy_rot_vel", "H"), ("rot_vel_max", "H"), ("trans_vel_max", "H"),
    ("rot_accel", "H"), ("rot_decel", "H"), ("rot_kp", "H"), ("rot_kv", "H"), ("rot_ki", "H"),
    ("trans_accel", "H"), ("trans_decel", "H"), ("trans_kp", "H"), ("trans_kv", "H"), ("trans_ki", "H"),
    ("front_bumps", "B"), ("rear_bumps", "B"), ("has_charger", "B"), ("sonar_cycle", "B"),
    ("reset_baud", "B"), ("gyro_type", "B"), ("drift_factor", "h"), ("aux2_baud", "B"), ("aux3_baud", "B"),
    ("ticks_mm", "H"), ("shutdown_voltage", "H"), ("firmware_version", "str"), ("gyro_cw", "H"),
    ("gyro_ccw", "H"), ("kinematics_delay", "B"), ("lat_vel_top", "H"), ("lat_accel_top", "H"),
    ("lat_vel_max", "H"), ("lat_accel", "H"), ("lat_decel", "H"), ("powerbot_charge_threshold", "H"),
    ("pdb_port", "B"), ("gyro_rate_limit", "H"), ("high_temperature_shutdown", "b"), ("power_bits", "H"),
    ("battery_type", "B"), ("state_of_charge_low", "H"), ("state_of_charge_shutdown", "H"),
    ("firmware_bootloader_version", "str"), ("config_flags", "I"), ("gyro_fw_version", "h"),
)
_CONFIG_NAMES = tuple(n for n, _ in CONFIG_FIELDS)


@dataclass(frozen=True, slots=True)
class ConfigPacket:
    """CONFIG packet, type 0x20 (ARIA's ArRobotConfigPacketReader.cpp). Every field is optional and positional:
    a short packet is fine."""

    robot_type: str | None = None
    subtype: str | None = None
    serial_number: str | None = None
    four_mots: int | None = None
    rot_vel_top: int | None = None
    trans_vel_top: int | None = None
    rot_accel_top: int | None = None
    trans_accel_top: int | None = None
    pwm_max: int | None = None
    name: str | None = None
    sip_cycle: int | None = None
    host_baud: int | None = None
    aux1_baud: int | None = None
    has_gripper: int | None = None
    front_sonar: int | None = None
    rear_sonar: int | None = None
    low_battery: int | None = None
    rev_count: int | None = None
    watchdog: int | None = None
    normal_mpacs: int | None = None
    stall_val: int | None = None
    stall_count: int | None = None
    joy_vel: int | None = None
    joy_rot_vel: int | None = None
    rot_vel_max: int | None = None
    trans_vel_max: int | None = None
    rot_accel: int | None = None
    rot_decel: int | None = None
    rot_kp: int | None = None
    rot_kv: int | None = None
    rot_ki: int | None = None
    trans_accel: int | None = None
    trans_decel: int | None = None
    trans_kp: int | None = None
    trans_kv: int | None = None
    trans_ki: int | None = None
    front_bumps: int | None = None
    rear_bumps: int | None = None
    has_charger: int | None = None
    sonar_cycle: int | None = None
    reset_baud: int | None = None
    gyro_type: int | None = None
    drift_factor: int | None = None
    aux2_baud: int | None = None
    aux3_baud: int | None = None
    ticks_mm: int | None = None
    shutdown_voltage: int | None = None
    firmware_version: str | None = None
    gyro_cw: int | None = None
    gyro_ccw: int | None = None
    kinematics_delay: int | None = None
    lat_vel_top: int | None = None
    lat_accel_top: int | None = None
    lat_vel_max: int | None = None
    lat_accel: int | None = None
    lat_decel: int | None = None
    powerbot_charge_threshold: int | None = None
    pdb_port: int | None = None
    gyro_rate_limit: int | None = None
    high_temperature_shutdown: int | None = None
    power_bits: int | None = None
    battery_type: int | None = None
    state_of_charge_low: int | None = None
    state_of_charge_shutdown: int | None = None
    firmware_bootloader_version: str | None = None
    config_flags: int | None = None
    gyro_fw_version: int | None = None
    extra: bytes = b""

    def __post_init__(self) -> None:
        _check_positional(self, _CONFIG_NAMES)

    def present(self) -> dict[str, int | str]:
        """The fields the packet carried, by name."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if f.name != "extra" and getattr(self, f.name) is not None}


@dataclass(frozen=True, slots=True)
class EncoderPacket:
    """ENCODER packet, type 0x90: raw left and right encoder ticks (ARIA's ArRobot.cpp, processEncoderPacket)."""

    left: int
    right: int


@dataclass(frozen=True, slots=True)
class IoPacket:
    """IO packet, type 0xF0: digital inputs, digital outputs, analog (u16) values (ARIA's ArRobot.cpp,
    processIOPacket)."""

    digin: tuple[int, ...] = ()
    digout: tuple[int, ...] = ()
    analog: tuple[int, ...] = ()


@dataclass(frozen=True, slots=True)
class SimStat:
    """MobileSim SIMSTAT, type 0x62, in the layout the MobileSim code writes (MobileSim's EmulatePioneer.cc,
    sendSIMSTAT).

    True pose in mm and degrees; lat/lon in deg × 10⁷; altitude in cm; odometry error × 10⁷.
    """

    reserved1: str = ""
    reserved2: str = ""
    flags: int = 0
    sim_interval: int = 100
    real_interval: int = 100
    last_interval: int = 100
    true_x: int = 0
    true_y: int = 0
    true_z: int = 0
    true_th: int = 0
    latitude: int = 0
    longitude: int = 0
    altitude: int = 0
    gps_dop: int = -1
    odom_error_x: int = 0
    odom_error_y: int = 0
    odom_error_th: int = 0
    extra: bytes = b""


@dataclass(frozen=True, slots=True)
class SimDevice:
    """One device entry of SIMINFO."""

    name: str
    type: str
    index: int
    status: int


@dataclass(frozen=True, slots=True)
class SimInfo:
    """MobileSim SIMINFO, type 0x63 (MobileSim's EmulatePioneer.cc)."""

    app_name: str
    version: str
    features: int
    devices: tuple[SimDevice, ...] = ()
    extra: bytes = b""


@dataclass(frozen=True, slots=True)
class MapChanged:
    """MobileSim map-changed notice, type 0x66 (MobileSim's EmulatePioneer.cc)."""

    user: int
    status: int
    filename: str
    extra: bytes = b""


@dataclass(frozen=True, slots=True)
class LaserPacket:
    """MobileSim standard laser packet, type 0x60 (MobileSim's EmulatePioneer.cc): ranges in mm."""

    x: int
    y: int
    th: int
    total: int
    first: int
    ranges: tuple[int, ...] = ()
    extra: bytes = b""


@dataclass(frozen=True, slots=True)
class ExtendedLaserPacket:
    """MobileSim extended laser packet, type 0x61 (MobileSim's EmulatePioneer.cc): (range mm, reflectance) per
    reading."""

    total: int
    first: int
    readings: tuple[tuple[int, int], ...] = ()
    device: int = 0
    flags: int = 0
    extra: bytes = b""


@dataclass(frozen=True, slots=True)
class RawPacket:
    """A packet of a type we do not decode: its type byte and payload, kept whole."""

    ptype: int
    payload: bytes = b""

    def __post_init__(self) -> None:
        if not 0 <= self.ptype <= 255:
            raise LocalProtocolError("packet type is not a byte")


RobotPacket = (
    SyncReply | Sip | ConfigPacket | EncoderPacket | IoPacket | SimStat | SimInfo | MapChanged
    | LaserPacket | ExtendedLaserPacket | RawPacket
)
