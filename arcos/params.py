"""Robot subtype parameters: conversion factors, geometry, sonar ring and laser (ARIA's params/<subtype>.p).

The SYNC2 reply names the robot's subtype ("p3dx", "p3at-sh", "amigo", ...); the subtype picks the conversion
factors between robot units on the wire and SI units above the protocol (docs/client.md). The facts of every model
come from ARIA's ``params/<subtype>.p`` and MobileSim's ``PioneerRobotModels.world.inc`` (``arcos.models``);
this module turns them into ``RobotParams`` in SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from arcos.errors import ArcosError
from arcos.models import MODEL_FACTS, LaserMount, ModelFacts, SonarUnit

__all__ = [
    "LMS200", "P3DX", "P3DX_SH", "ROBOT_PARAMS", "LaserSpec", "RobotParams", "SonarPose", "from_facts", "params_for",
]


@dataclass(frozen=True, slots=True)
class SonarPose:
    """One transducer's pose on the robot, in the robot frame (x forward, y left), SI units."""

    x: float  # m
    y: float  # m
    th: float  # rad

    @classmethod
    def from_mm_deg(cls, x_mm: float, y_mm: float, th_deg: float) -> SonarPose:
        return cls(x_mm / 1000.0, y_mm / 1000.0, math.radians(th_deg))


@dataclass(frozen=True, slots=True)
class LaserSpec:
    """A simulated laser range finder: its mount on the robot (SI) and its scan (MobileSim's
    PioneerRobotModels.world.inc).

    Defaults are MobileSim's SICK LMS-200 (``sicklms200``): 181 readings over 180°, 0-32.767 m, uniform range
    noise of ±5 mm and reading-angle noise of ±0.0007 rad. ``reverse``: readings run right to left.
    """

    x: float = 0.0  # m
    y: float = 0.0  # m
    th: float = 0.0  # rad
    reverse: bool = False
    fov_deg: float = 180.0
    resolution_deg: float = 1.0
    min_range: float = 0.0  # m
    max_range: float = 32.767  # m
    range_noise: float = 0.005  # m, half-width
    angle_noise: float = 0.0007  # rad, half-width

    @classmethod
    def mounted(cls, mount: LaserMount) -> LaserSpec:
        return cls(mount.x_mm / 1000.0, mount.y_mm / 1000.0, math.radians(mount.th_deg), mount.reverse)


LMS200 = LaserSpec()


@dataclass(frozen=True, slots=True)
class RobotParams:
    """Per-subtype parameters (ARIA's params/p3dx.p, ArRobotTypes.cpp, ArRobotParams.cpp).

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
    sim_sonar_poses: tuple[SonarPose, ...] = ()  # MobileSim's transducers (the emulator casts these); () = same
    sim_sonar_fixed: tuple[int, ...] = ()  # MobileSim transducers that always read the maximum range
    abs_max_vel: float = 2.2  # m/s, ARIA MaxVelocity
    abs_max_rot_vel: float = math.radians(500.0)  # rad/s, ARIA MaxRVelocity
    laser: LaserSpec | None = None  # ARIA's Laser_1 mount, as a client places the scan
    sim_laser: LaserSpec | None = None  # MobileSim's laser (the emulator's)

    @property
    def emulated_sonar(self) -> tuple[SonarPose, ...]:
        """The transducers a MobileSim-like simulator casts from (its own table where it differs from ARIA's)."""
        return self.sim_sonar_poses or self.sonar_poses


def _poses(units: tuple[SonarUnit, ...]) -> tuple[SonarPose, ...]:
    return tuple(SonarPose.from_mm_deg(*u) for u in units)


def from_facts(f: ModelFacts) -> RobotParams:
    """A model's ``RobotParams``: ARIA's facts for the client, MobileSim's for the emulator (``arcos.models``).

    Session defaults are MobileSim's for every model (EmulatePioneer: TransVelMax 3000 mm/s, TransAccel and
    TransDecel 300 mm/s², RotVelMax 150 deg/s, RotAccel and RotDecel 100 deg/s², watchdog 2 s, EmulatePioneer.hh).
    """
    return RobotParams(
        subtype=f.subtype, robot_class="Pioneer", dist_conv=f.dist_conv, angle_conv=2.0 * math.pi / 4096.0,
        vel_conv=f.vel_conv, range_conv=1.0, diff_conv=f.diff_conv, vel2_divisor=20.0, radius=f.radius_mm / 1000.0,
        width=f.width_mm / 1000.0, length=f.length_mm / 1000.0, sonar_poses=_poses(f.sonar), sonar_min_range=0.1,
        sonar_max_range=5.0, max_vel=f.sim_max_speed[0], max_rot_vel=f.sim_max_speed[1], trans_accel=0.3,
        trans_decel=0.3, rot_accel=math.radians(100.0), rot_decel=math.radians(100.0), trans_vel_max_default=3.0,
        rot_vel_max_default=math.radians(150.0), watchdog_s=2.0,
        sim_sonar_poses=() if f.sim_sonar == f.sonar else _poses(f.sim_sonar), sim_sonar_fixed=f.sim_sonar_fixed,
        abs_max_vel=f.max_vel_mm / 1000.0, abs_max_rot_vel=math.radians(f.max_rot_vel_deg),
        laser=None if f.laser is None else LaserSpec.mounted(f.laser),
        sim_laser=None if f.sim_laser is None else LaserSpec.mounted(f.sim_laser),
    )


ROBOT_PARAMS: dict[str, RobotParams] = {f.subtype: from_facts(f) for f in MODEL_FACTS}
P3DX = ROBOT_PARAMS["p3dx"]
P3DX_SH = ROBOT_PARAMS["p3dx-sh"]


def params_for(subtype: str) -> RobotParams:
    """The parameters for a subtype name as the SYNC2 reply gives it (ARIA lowercases it)."""
    try:
        return ROBOT_PARAMS[subtype.lower()]
    except KeyError:
        known = ", ".join(sorted(ROBOT_PARAMS))
        raise ArcosError(f"unknown robot subtype {subtype!r} (known: {known})") from None
