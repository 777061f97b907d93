"""Robot units <-> SI and ARIA's unwrapping of the 15-bit position counters (ARIA's params/<subtype>.p,
ArRobot.cpp processMotorPacket).

Everything above ``arcos`` works in SI (m, m/s, rad, rad/s, s). The factors come from the robot's subtype
(``arcos.params``): positions in DistConvFactor mm per unit (0.485 for p3dx, 1.0 for p3dx-sh), headings in
2π/4096 rad per unit, wheel velocities in VelConvFactor mm/s, SIP ROTVEL in 0.1 deg/s, sonar ranges in
RangeConvFactor mm, battery in decivolts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from arcos.params import RobotParams

__all__ = ["Units", "UnwrappedPose", "unwrap_pose", "wrap_angle"]

_WRAP = 0x8000  # 15-bit counters
_WRAP_MASK = 0x7FFF
_WRAP_THRESHOLD = 0x1000  # ARIA: a delta beyond ±4096 units is a wrap


def wrap_angle(a: float) -> float:
    """Angle wrapped to (-π, π]."""
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


@dataclass(frozen=True, slots=True)
class Units:
    """Conversions for one robot subtype, both ways (the client decodes, the emulator encodes)."""

    params: RobotParams

    # --- robot units -> SI -------------------------------------------------------------------------------
    def heading_rad(self, raw: int) -> float:
        return wrap_angle(raw * self.params.angle_conv)

    def wheel_mps(self, raw: int) -> float:
        return raw * self.params.vel_conv / 1000.0

    def rotvel_radps(self, raw_tenth_deg: int) -> float:
        """SIP ROTVEL field: 0.1 deg/s units (ARIA's ArRobot.cpp, processMotorPacket)."""
        return math.radians(raw_tenth_deg / 10.0)

    def rotvel_from_wheels(self, left_raw: int, right_raw: int) -> float:
        """ARIA's fallback when ROTVEL is missing: (R - L)/2 × DiffConvFactor rad/s (ArRobot.cpp)."""
        return (right_raw - left_raw) * self.params.vel_conv / 2.0 * self.params.diff_conv

    def range_m(self, raw: int) -> float:
        return raw * self.params.range_conv / 1000.0

    # --- SI -> robot units (what a robot puts on the wire) -------------------------------------------------
    def position_raw(self, m: float) -> int:
        """Position counter as MobileSim writes it: position ÷ DistConvFactor, low 16 bits."""
        return round(m * 1000.0 / self.params.dist_conv) & 0xFFFF

    def heading_raw(self, rad: float) -> int:
        """Heading in 2π/4096 units, in about ±2048."""
        return round(wrap_angle(rad) / self.params.angle_conv)

    def wheel_raw(self, mps: float) -> int:
        return round(mps * 1000.0 / self.params.vel_conv)

    def wheels_raw(self, v_mps: float, w_radps: float) -> tuple[int, int]:
        """(left, right) wheel velocities for (v, ω): L, R = v ∓ ω / DiffConvFactor (mm/s), the inverse of
        ``rotvel_from_wheels``."""
        d = w_radps / self.params.diff_conv  # mm/s of half the wheel-speed difference
        v = v_mps * 1000.0
        return (round((v - d) / self.params.vel_conv), round((v + d) / self.params.vel_conv))

    def rotvel_raw(self, w_radps: float) -> int:
        return round(math.degrees(w_radps) * 10.0)

    def range_raw(self, m: float) -> int:
        return round(m * 1000.0 / self.params.range_conv)


@dataclass(frozen=True, slots=True)
class UnwrappedPose:
    """What ``unwrap_pose`` keeps between SIPs: the unbounded odometric ``x, y`` (m) and the previous SIP's
    15-bit counters (``last_x`` is ``None`` before the first SIP and after a reset: the next SIP re-anchors)."""

    x: float = 0.0
    y: float = 0.0
    last_x: int | None = None
    last_y: int = 0


def _delta(new: int, old: int) -> int:
    """The counter change ``old`` -> ``new``, a jump beyond ±0x1000 units read as a wrap."""
    d = new - old
    if d > _WRAP_THRESHOLD:
        d -= _WRAP
    elif d < -_WRAP_THRESHOLD:
        d += _WRAP
    return d


def unwrap_pose(prev: UnwrappedPose, x_raw: int, y_raw: int, params: RobotParams) -> UnwrappedPose:
    """ARIA's odometry from one SIP's 15-bit XPOS/YPOS counters, applied to ``prev`` (pure).

    The low 15 bits are differenced against the previous SIP's, a delta beyond ±0x1000 units is a wrap
    (±0x8000), and delta × DistConvFactor is added to the unbounded pose. The first SIP (``prev.last_x`` None)
    sets the starting point, its counters read as signed 15-bit values so that a session that starts at the
    origin and backs up does not begin 15.9 m away (a choice: ARIA reads them unsigned, which gives the same
    pose whenever the session starts at 0, as MobileSim's do)."""
    xr, yr = x_raw & _WRAP_MASK, y_raw & _WRAP_MASK
    mm = params.dist_conv / 1000.0
    if prev.last_x is None:
        sx = xr - _WRAP if xr >= 0x4000 else xr
        sy = yr - _WRAP if yr >= 0x4000 else yr
        return UnwrappedPose(sx * mm, sy * mm, xr, yr)
    return UnwrappedPose(prev.x + _delta(xr, prev.last_x) * mm, prev.y + _delta(yr, prev.last_y) * mm, xr, yr)
