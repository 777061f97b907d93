"""Robot subtype parameters: conversion factors, geometry and sonar ring (reference §6-§7).

The SYNC2 reply names the robot's subtype ("p3dx", "p3dx-sh"); the subtype picks the conversion factors
between robot units on the wire and SI units above the protocol (pitfall 9). Values follow ARIA's
``params/p3dx.p`` / ``p3dx-sh.p`` and MobileSim's ``PioneerRobotModels.world.inc``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from arcos.errors import ArcosError

__all__ = ["P3DX", "P3DX_SH", "ROBOT_PARAMS", "RobotParams", "SonarPose", "params_for"]


@dataclass(frozen=True, slots=True)
class SonarPose:
    """One transducer's pose on the robot, in the robot frame (x forward, y left), SI units."""

    x: float  # m
    y: float  # m
    th: float  # rad

    @classmethod
    def from_mm_deg(cls, x_mm: float, y_mm: float, th_deg: float) -> SonarPose:
        return cls(x_mm / 1000.0, y_mm / 1000.0, math.radians(th_deg))


# Reference §7 table (ARIA p3dx.p, p3dx-sh.p, ArRobotP3DX and MobileSim agree): (x mm, y mm, th deg).
_P3DX_SONAR_MM_DEG: tuple[tuple[int, int, int], ...] = (
    (69, 136, 90), (114, 119, 50), (148, 78, 30), (166, 27, 10),
    (166, -27, -10), (148, -78, -30), (114, -119, -50), (69, -136, -90),
    (-157, -136, -90), (-203, -119, -130), (-237, -78, -150), (-255, -27, -170),
    (-255, 27, 170), (-237, 78, 150), (-203, 119, 130), (-157, 136, 90),
)


@dataclass(frozen=True, slots=True)
class RobotParams:
    """Per-subtype parameters (reference §6 conversion table, §7 physical parameters).

    Conversion factors are in robot units as ARIA names them: ``dist_conv`` mm per position unit,
    ``angle_conv`` rad per angle unit, ``vel_conv`` mm/s per velocity unit, ``range_conv`` mm per sonar
    unit, ``diff_conv`` rad/s per mm/s of half the wheel-speed difference, ``vel2_divisor`` mm/s per VEL2
    byte unit. Limits are SI.
    """

    subtype: str
    robot_class: str
    dist_conv: float
    angle_conv: float
    vel_conv: float
    range_conv: float
    diff_conv: float
    vel2_divisor: float
    radius: float  # m, ARIA RobotRadius
    width: float  # m
    length: float  # m
    sonar_poses: tuple[SonarPose, ...]
    sonar_min_range: float  # m (MobileSim model)
    sonar_max_range: float  # m (MobileSim model)
    max_vel: float  # m/s, MobileSim p3dx max_speed x
    max_rot_vel: float  # rad/s, MobileSim p3dx max_speed theta
    trans_accel: float  # m/s^2, EmulatePioneer default TransAccel
    trans_decel: float  # m/s^2
    rot_accel: float  # rad/s^2, EmulatePioneer default RotAccel
    rot_decel: float  # rad/s^2
    trans_vel_max_default: float  # m/s, CONFIG TransVelMax (session value)
    rot_vel_max_default: float  # rad/s, CONFIG RotVelMax (session value)
    watchdog_s: float  # s, CONFIG Watchdog


_COMMON: dict[str, object] = dict(
    robot_class="Pioneer",
    angle_conv=2.0 * math.pi / 4096.0,
    vel_conv=1.0,
    range_conv=1.0,
    diff_conv=0.0056,
    vel2_divisor=20.0,
    radius=0.250,
    width=0.425,
    length=0.511,
    sonar_poses=tuple(SonarPose.from_mm_deg(*p) for p in _P3DX_SONAR_MM_DEG),
    sonar_min_range=0.1,
    sonar_max_range=5.0,
    max_vel=1.0,
    max_rot_vel=1.74,
    trans_accel=0.3,
    trans_decel=0.3,
    rot_accel=math.radians(100.0),
    rot_decel=math.radians(100.0),
    trans_vel_max_default=3.0,
    rot_vel_max_default=math.radians(150.0),
    watchdog_s=2.0,
)

P3DX = RobotParams(subtype="p3dx", dist_conv=0.485, **_COMMON)  # type: ignore[arg-type]
P3DX_SH = RobotParams(subtype="p3dx-sh", dist_conv=1.0, **_COMMON)  # type: ignore[arg-type]

ROBOT_PARAMS: dict[str, RobotParams] = {p.subtype: p for p in (P3DX, P3DX_SH)}


def params_for(subtype: str) -> RobotParams:
    """The parameters for a subtype name as the SYNC2 reply gives it (ARIA lowercases it)."""
    try:
        return ROBOT_PARAMS[subtype.lower()]
    except KeyError:
        known = ", ".join(sorted(ROBOT_PARAMS))
        raise ArcosError(f"unknown robot subtype {subtype!r} (known: {known})") from None
