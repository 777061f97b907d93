"""Robot packet codec: construct definitions (the declarative source of truth) and a fast SIP path.

``decode_robot_packet(body)`` turns a frame body (type byte + payload) into one of the dataclasses of
``arcos.packets``; ``encode_robot_packet(packet)`` does the reverse. Each packet type (ARIA's ArRobot.cpp,
MobileSim's EmulatePioneer.cc) is a construct ``Struct`` below; optional trailing fields are ``Optional`` members,
so a packet may end wherever its bytes end (ARIA's ArRobot.cpp, processMotorPacket) and ``extra`` takes any bytes
left over. construct is slow for the 10 Hz x N robots SIP stream, so SIPs go through ``_decode_sip_fast`` /
``_encode_sip_fast`` (``struct``), which the tests check byte for byte against the construct definition. Nothing
outside this module sees a construct ``Container``.
Parsers that read network input are not ``.compile()``d.
"""

from __future__ import annotations

import struct
from typing import Any

import construct as cs

from arcos.constants import PacketType
from arcos.errors import LocalProtocolError, RemoteProtocolError
from arcos.packets import (
    CONFIG_FIELDS,
    SIP_OPTIONAL_FIELDS,
    ConfigPacket,
    EncoderPacket,
    ExtendedLaserPacket,
    IoPacket,
    LaserPacket,
    MapChanged,
    RawPacket,
    RobotPacket,
    SimDevice,
    SimInfo,
    SimStat,
    Sip,
    SonarReading,
    SyncReply,
)

__all__ = [
    "decode_robot_packet",
    "decode_robot_packet_construct",
    "encode_robot_packet",
    "encode_robot_packet_construct",
    "robot_packet_type",
]

# --- construct definitions ---------------------------------------------------------------------------------

CString = cs.ExprAdapter(
    cs.NullTerminated(cs.GreedyBytes),
    decoder=lambda obj, ctx: obj.decode("latin-1"),
    encoder=lambda obj, ctx: obj.encode("latin-1"),
)

_FMT: dict[str, Any] = {
    "B": cs.Int8ul, "b": cs.Int8sl, "H": cs.Int16ul, "h": cs.Int16sl, "I": cs.Int32ul, "i": cs.Int32sl,
    "str": CString,
}

SYNC2_REPLY = cs.Struct(
    "name" / cs.Optional(CString),
    "robot_class" / cs.Optional(CString),
    "subtype" / cs.Optional(CString),
    "extra" / cs.GreedyBytes,
)

SIP = cs.Struct(
    "x" / cs.Int16ul,
    "y" / cs.Int16ul,
    "th" / cs.Int16sl,
    "left_vel" / cs.Int16sl,
    "right_vel" / cs.Int16sl,
    "battery" / cs.Int8ul,
    "stall_bumpers" / cs.Int16ul,
    "control" / cs.Int16sl,
    "flags" / cs.Int16ul,
    "compass" / cs.Int8ul,
    "sonar" / cs.PrefixedArray(cs.Int8ul, cs.Struct("number" / cs.Int8ul, "range" / cs.Int16ul)),
    *[name / cs.Optional(_FMT[fmt]) for name, fmt in SIP_OPTIONAL_FIELDS],
    "extra" / cs.GreedyBytes,
)

CONFIG = cs.Struct(
    *[name / cs.Optional(_FMT[fmt]) for name, fmt in CONFIG_FIELDS],
    "extra" / cs.GreedyBytes,
)

ENCODER = cs.Struct("left" / cs.Int32sl, "right" / cs.Int32sl, cs.Terminated)

IO = cs.Struct(
    "digin" / cs.PrefixedArray(cs.Int8ul, cs.Int8ul),
    "digout" / cs.PrefixedArray(cs.Int8ul, cs.Int8ul),
    "analog" / cs.PrefixedArray(cs.Int8ul, cs.Int16ul),
    cs.Terminated,
)

SIMSTAT = cs.Struct(
    "reserved1" / CString,
    "reserved2" / CString,
    "flags" / cs.Int32ul,
    "sim_interval" / cs.Int16ul,
    "real_interval" / cs.Int16ul,
    "last_interval" / cs.Int16ul,
    "true_x" / cs.Int32sl,
    "true_y" / cs.Int32sl,
    "true_z" / cs.Int32sl,
    "true_th" / cs.Int32sl,
    "latitude" / cs.Int32sl,
    "longitude" / cs.Int32sl,
    "altitude" / cs.Int32sl,
    "gps_dop" / cs.Int32sl,
    "odom_error_x" / cs.Int32sl,
    "odom_error_y" / cs.Int32sl,
    "odom_error_th" / cs.Int32sl,
    "extra" / cs.GreedyBytes,
)

SIMINFO = cs.Struct(
    "app_name" / CString,
    "version" / CString,
    "features" / cs.Int32ul,
    "devices" / cs.PrefixedArray(
        cs.Int32ul,
        cs.Struct("name" / CString, "type" / CString, "index" / cs.Int8ul, "status" / cs.Int32ul),
    ),
    "extra" / cs.GreedyBytes,
)

MAP_CHANGED = cs.Struct("user" / cs.Int8ul, "status" / cs.Int8sl, "filename" / CString, "extra" / cs.GreedyBytes)

LASER = cs.Struct(
    "x" / cs.Int16sl,
    "y" / cs.Int16sl,
    "th" / cs.Int16sl,
    "total" / cs.Int16ul,
    "first" / cs.Int16ul,
    "ranges" / cs.PrefixedArray(cs.Int8ul, cs.Int16ul),
    "extra" / cs.GreedyBytes,
)

LASER_EXTENDED = cs.Struct(
    "total" / cs.Int16ul,
    "first" / cs.Int16ul,
    "readings" / cs.PrefixedArray(
        cs.Int8ul, cs.Struct("range" / cs.Int16ul, "reflectance" / cs.Int8ul, cs.Padding(2))
    ),
    "device" / cs.Int8ul,
    "flags" / cs.Int8ul,
    "extra" / cs.GreedyBytes,
)


def _plain(c: Any) -> dict[str, Any]:
    return {k: v for k, v in c.items() if not k.startswith("_")}


def _parse(struct_: Any, payload: bytes, what: str) -> Any:
    try:
        return struct_.parse(payload)
    except cs.ConstructError as e:
        raise RemoteProtocolError(f"malformed {what} packet ({len(payload)} payload bytes): {e}") from None


def _sip_from_container(c: Any, ptype: int) -> Sip:
    d = _plain(c)
    d["sonar"] = tuple(SonarReading(s.number, s.range) for s in d["sonar"])
    return Sip(ptype=ptype, **d)


def _decode_construct(ptype: int, payload: bytes) -> RobotPacket:
    if ptype in (PacketType.SYNC0, PacketType.SYNC1) and not payload:
        return SyncReply(ptype)
    if ptype == PacketType.SYNC2:
        d = _plain(_parse(SYNC2_REPLY, payload, "SYNC2 reply"))
        if d.pop("extra"):
            return RawPacket(ptype, payload)
        return SyncReply(2, **d)
    if ptype in (PacketType.SIP_STOPPED, PacketType.SIP_MOVING):
        return _sip_from_container(_parse(SIP, payload, "SIP"), ptype)
    if ptype == PacketType.CONFIG:
        return ConfigPacket(**_plain(_parse(CONFIG, payload, "CONFIG")))
    if ptype == PacketType.ENCODER:
        return EncoderPacket(**_plain(_parse(ENCODER, payload, "ENCODER")))
    if ptype == PacketType.IO:
        d = _plain(_parse(IO, payload, "IO"))
        return IoPacket(tuple(d["digin"]), tuple(d["digout"]), tuple(d["analog"]))
    if ptype == PacketType.SIMSTAT:
        return SimStat(**_plain(_parse(SIMSTAT, payload, "SIMSTAT")))
    if ptype == PacketType.SIMINFO:
        d = _plain(_parse(SIMINFO, payload, "SIMINFO"))
        devs = tuple(SimDevice(x.name, x.type, x.index, x.status) for x in d.pop("devices"))
        return SimInfo(devices=devs, **d)
    if ptype == PacketType.MAP_CHANGED:
        return MapChanged(**_plain(_parse(MAP_CHANGED, payload, "map-changed")))
    if ptype == PacketType.LASER:
        d = _plain(_parse(LASER, payload, "laser"))
        d["ranges"] = tuple(d["ranges"])
        return LaserPacket(**d)
    if ptype == PacketType.LASER_EXTENDED:
        d = _plain(_parse(LASER_EXTENDED, payload, "extended laser"))
        d["readings"] = tuple((r.range, r.reflectance) for r in d["readings"])
        return ExtendedLaserPacket(**d)
    return RawPacket(ptype, payload)


def _fields_dict(p: Any, names: tuple[str, ...]) -> dict[str, Any]:
    return {n: getattr(p, n) for n in names}


def _build(struct_: Any, obj: dict[str, Any], what: str) -> bytes:
    try:
        return bytes(struct_.build(obj))
    except (cs.ConstructError, UnicodeEncodeError) as e:
        raise LocalProtocolError(f"cannot encode {what}: {e}") from None


_SIP_NAMES = ("x", "y", "th", "left_vel", "right_vel", "battery", "stall_bumpers", "control", "flags", "compass")
_SIP_OPT = tuple(n for n, _ in SIP_OPTIONAL_FIELDS)
_CONFIG_NAMES = tuple(n for n, _ in CONFIG_FIELDS)


def robot_packet_type(packet: RobotPacket) -> int:
    """The type byte a packet is sent with."""
    if isinstance(packet, (Sip, RawPacket)):
        return packet.ptype
    if isinstance(packet, SyncReply):
        return packet.seq
    return _TYPE_OF[type(packet)]


_TYPE_OF: dict[type, int] = {
    ConfigPacket: PacketType.CONFIG,
    EncoderPacket: PacketType.ENCODER,
    IoPacket: PacketType.IO,
    SimStat: PacketType.SIMSTAT,
    SimInfo: PacketType.SIMINFO,
    MapChanged: PacketType.MAP_CHANGED,
    LaserPacket: PacketType.LASER,
    ExtendedLaserPacket: PacketType.LASER_EXTENDED,
}


def _encode_construct_payload(p: RobotPacket) -> bytes:
    if isinstance(p, SyncReply):
        if p.seq != 2 or p.name is None:
            return b""
        return _build(SYNC2_REPLY, dict(name=p.name, robot_class=p.robot_class, subtype=p.subtype, extra=b""),
                      "SYNC2 reply")
    if isinstance(p, Sip):
        d = _fields_dict(p, _SIP_NAMES + _SIP_OPT)
        d["sonar"] = [dict(number=s.number, range=s.range) for s in p.sonar]
        d["extra"] = p.extra
        return _build(SIP, d, "SIP")
    if isinstance(p, ConfigPacket):
        return _build(CONFIG, {**_fields_dict(p, _CONFIG_NAMES), "extra": p.extra}, "CONFIG")
    if isinstance(p, EncoderPacket):
        return _build(ENCODER, dict(left=p.left, right=p.right), "ENCODER")
    if isinstance(p, IoPacket):
        return _build(IO, dict(digin=list(p.digin), digout=list(p.digout), analog=list(p.analog)), "IO")
    if isinstance(p, SimStat):
        names = tuple(SIMSTAT.subcons[i].name for i in range(len(SIMSTAT.subcons)))
        return _build(SIMSTAT, _fields_dict(p, names), "SIMSTAT")
    if isinstance(p, SimInfo):
        devs = [dict(name=d.name, type=d.type, index=d.index, status=d.status) for d in p.devices]
        return _build(SIMINFO, dict(app_name=p.app_name, version=p.version, features=p.features, devices=devs,
                                    extra=p.extra), "SIMINFO")
    if isinstance(p, MapChanged):
        return _build(MAP_CHANGED, dict(user=p.user, status=p.status, filename=p.filename, extra=p.extra),
                      "map-changed")
    if isinstance(p, LaserPacket):
        return _build(LASER, dict(x=p.x, y=p.y, th=p.th, total=p.total, first=p.first, ranges=list(p.ranges),
                                  extra=p.extra), "laser")
    if isinstance(p, ExtendedLaserPacket):
        rd = [dict(range=r, reflectance=f) for r, f in p.readings]
        return _build(LASER_EXTENDED, dict(total=p.total, first=p.first, readings=rd, device=p.device,
                                           flags=p.flags, extra=p.extra), "extended laser")
    return p.payload


# --- the fast SIP path ------------------------------------------------------------------------------------

_SIP_HEAD = struct.Struct("<HHhhhBHhHBB")  # fixed fields up to and including the sonar count
_SONAR_PAIR = struct.Struct("<BH")
_OPT_STRUCTS = tuple((name, struct.Struct("<" + fmt)) for name, fmt in SIP_OPTIONAL_FIELDS)
_SONAR_FMT_CACHE: dict[int, struct.Struct] = {}


def _sonar_struct(n: int) -> struct.Struct:
    s = _SONAR_FMT_CACHE.get(n)
    if s is None:
        s = _SONAR_FMT_CACHE[n] = struct.Struct("<" + "BH" * n)
    return s


def _decode_sip_fast(ptype: int, payload: bytes) -> Sip:
    n_pay = len(payload)
    if n_pay < _SIP_HEAD.size:
        raise RemoteProtocolError(f"malformed SIP packet ({n_pay} payload bytes): too short")
    x, y, th, lv, rv, batt, stall, control, flags, compass, n = _SIP_HEAD.unpack_from(payload, 0)
    off = _SIP_HEAD.size
    end = off + 3 * n
    if end > n_pay:
        raise RemoteProtocolError(f"malformed SIP packet ({n_pay} payload bytes): {n} sonar readings announced")
    flat = _sonar_struct(n).unpack_from(payload, off)
    sonar = tuple(map(SonarReading, flat[0::2], flat[1::2]))
    opt: dict[str, int] = {}
    off = end
    for name, st in _OPT_STRUCTS:
        if off + st.size > n_pay:
            break
        opt[name] = st.unpack_from(payload, off)[0]
        off += st.size
    return Sip(x, y, th, lv, rv, batt, stall, control, flags, compass, sonar, ptype=ptype,
               extra=payload[off:], **opt)


def _encode_sip_fast(p: Sip) -> bytes:
    try:
        parts = [_SIP_HEAD.pack(p.x, p.y, p.th, p.left_vel, p.right_vel, p.battery, p.stall_bumpers, p.control,
                                p.flags, p.compass, len(p.sonar))]
        flat: list[int] = []
        for s in p.sonar:
            flat += (s.number, s.range)
        parts.append(_sonar_struct(len(p.sonar)).pack(*flat))
        for name, st in _OPT_STRUCTS:
            v = getattr(p, name)
            if v is None:
                break
            parts.append(st.pack(v))
    except struct.error as e:
        raise LocalProtocolError(f"cannot encode SIP: {e}") from None
    parts.append(p.extra)
    return b"".join(parts)


# --- public API -------------------------------------------------------------------------------------------


def decode_robot_packet(body: bytes) -> RobotPacket:
    """Decode a robot-to-client frame body. Unknown types give a RawPacket; malformed known types raise
    RemoteProtocolError."""
    if not body:
        raise RemoteProtocolError("empty packet body")
    ptype = body[0]
    if ptype == PacketType.SIP_STOPPED or ptype == PacketType.SIP_MOVING:
        return _decode_sip_fast(ptype, body[1:])
    return _decode_construct(ptype, body[1:])


def decode_robot_packet_construct(body: bytes) -> RobotPacket:
    """Decode with the construct definitions only (the reference the fast path is tested against)."""
    if not body:
        raise RemoteProtocolError("empty packet body")
    return _decode_construct(body[0], body[1:])


def encode_robot_packet(packet: RobotPacket) -> bytes:
    """Frame body (type byte + payload) for a robot packet."""
    payload = _encode_sip_fast(packet) if isinstance(packet, Sip) else _encode_construct_payload(packet)
    return bytes((robot_packet_type(packet),)) + payload


def encode_robot_packet_construct(packet: RobotPacket) -> bytes:
    """Frame body built with the construct definitions only."""
    return bytes((robot_packet_type(packet),)) + _encode_construct_payload(packet)

