"""The robot models: facts from ARIA's parameter files and MobileSim's model definitions (ARIA's params/<subtype>.p,
MobileSim's PioneerRobotModels.world.inc).

Two sources describe each model and both are kept, because they disagree in small ways:

* ARIA's ``params/<subtype>.p`` is what a client believes: the conversion factors it picks from the SYNC2
  subtype, RobotRadius, width and length, the absolute speed limits (MaxVelocity, MaxRVelocity), the sonar
  ring (``SonarUnit`` poses, mm and degrees) and where the first laser sits (LaserX, LaserY, LaserTh).
* MobileSim's ``PioneerRobotModels.world.inc`` (AMRISim's copy) is what the simulator does: its own copy of
  the conversion factors, the speed caps (``max_speed``), the sonar poses it casts from (the amigo's differ
  from ARIA's by a few mm; the powerbot has four placeholder transducers that always read the maximum range,
  the peoplebot-sh casts only 24 of ARIA's 32) and the laser it carries (a SICK LMS-200 on every model here
  except the amigo ones, at the model's own mount pose, some scanning right to left).

Values are plain numbers here; ``arcos.params`` turns them into ``RobotParams`` in SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["MODEL_FACTS", "LaserMount", "ModelFacts", "SonarUnit"]

SonarUnit = tuple[int, int, int]  # x mm, y mm, heading deg (robot frame: x forward, y left)


@dataclass(frozen=True, slots=True)
class LaserMount:
    """Where a laser sits on the robot (mm, mm, deg) and whether its readings run right to left (ARIA's
    ArSimulatedLaser.cpp)."""

    x_mm: float
    y_mm: float
    th_deg: float
    reverse: bool = False


@dataclass(frozen=True, slots=True)
class ModelFacts:
    """One model as ARIA's parameter file and MobileSim's model definition give it (module docstring)."""

    subtype: str
    # ARIA params/<subtype>.p
    dist_conv: float
    vel_conv: float
    diff_conv: float
    radius_mm: float
    width_mm: float
    length_mm: float
    max_vel_mm: float  # MaxVelocity, absolute mm/s
    max_rot_vel_deg: float  # MaxRVelocity, absolute deg/s
    sonar: tuple[SonarUnit, ...]
    laser: LaserMount | None  # Laser_1 (LaserX/Y/Th), None when the file names no laser type
    # MobileSim PioneerRobotModels.world.inc
    sim_max_speed: tuple[float, float]  # max_speed: m/s, rad/s
    sim_sonar: tuple[SonarUnit, ...]
    sim_laser: LaserMount | None
    sim_sonar_fixed: tuple[int, ...] = ()  # transducers with a zero-width range window: always max range


_P3DX_RING: tuple[SonarUnit, ...] = (
    (69, 136, 90), (114, 119, 50), (148, 78, 30), (166, 27, 10),
    (166, -27, -10), (148, -78, -30), (114, -119, -50), (69, -136, -90),
    (-157, -136, -90), (-203, -119, -130), (-237, -78, -150), (-255, -27, -170),
    (-255, 27, 170), (-237, 78, 150), (-203, 119, 130), (-157, 136, 90),
)
_P3AT_RING: tuple[SonarUnit, ...] = (
    (147, 136, 90), (193, 119, 50), (227, 79, 30), (245, 27, 10),
    (245, -27, -10), (227, -79, -30), (193, -119, -50), (147, -136, -90),
    (-144, -136, -90), (-189, -119, -130), (-223, -79, -150), (-241, -27, -170),
    (-241, 27, 170), (-223, 79, 150), (-189, 119, 130), (-144, 136, 90),
)
_AMIGO_RING_ARIA: tuple[SonarUnit, ...] = (
    (76, 100, 90), (125, 75, 41), (150, 30, 15), (150, -30, -15),
    (125, -75, -41), (76, -100, -90), (-140, -58, -145), (-140, 58, 145),
)
_AMIGO_SH_RING_ARIA: tuple[SonarUnit, ...] = (
    (70, 100, 90), (125, 75, 41), (144, 30, 15), (144, -30, -15),
    (120, -75, -41), (70, -100, -90), (-146, -58, -145), (-146, 58, 145),
)
_AMIGO_RING_SIM: tuple[SonarUnit, ...] = (
    (70, 100, 90), (120, 75, 41), (144, 30, 15), (144, -30, -15),
    (120, -75, -41), (70, -100, -90), (-146, -58, -145), (-146, 58, 145),
)
# the peoplebot's upper ring: 8 in front of the lower one, 8 behind it
_PEOPLEBOT_UPPER: tuple[SonarUnit, ...] = (
    (-20, 136, 90), (24, 119, 50), (58, 78, 30), (77, 27, 10),
    (77, -27, -10), (58, -78, -30), (24, -119, -50), (-20, -136, -90),
    (-191, -136, -90), (-237, -119, -130), (-271, -78, -150), (-290, -27, -170),
    (-290, 27, 170), (-271, 78, 150), (-237, 119, 130), (-191, 136, 90),
)
_PATROLBOT_RING: tuple[SonarUnit, ...] = (
    (83, 229, 90), (169, 202, 55), (232, 134, 30), (263, 46, 10),
    (263, -46, -10), (232, -134, -30), (169, -202, -55), (83, -229, -90),
    (-83, -229, -90), (-169, -202, -125), (-232, -134, -150), (-263, -46, -170),
    (-263, 46, 170), (-232, 134, 150), (-169, 202, 125), (-83, 229, 90),
)
_POWERBOT_FRONT = (
    (152, 278, 90), (200, 267, 65), (241, 238, 45), (274, 200, 35), (300, 153, 25), (320, 96, 15), (332, 33, 5),
)
_POWERBOT_RIGHT = (
    (332, -33, -5), (320, -96, -15), (300, -153, -25), (274, -200, -35), (241, -238, -45), (200, -267, -65),
    (152, -278, -90),
)
_POWERBOT_REAR_RIGHT = (
    (-298, -278, -90), (-347, -267, -115), (-388, -238, -135), (-420, -200, -145), (-447, -153, -155),
    (-467, -96, -165), (-478, -33, -175),
)
_POWERBOT_REAR_LEFT = (
    (-478, 33, 175), (-467, 96, 165), (-447, 153, 155), (-420, 200, 145), (-388, 238, 135), (-347, 267, 115),
    (-298, 278, 90),
)
# ARIA: units 7, 15 and 23 are placeholders at (0, 0, -180) and unit 31 is not listed (ARIA leaves it at 0, 0, 0)
_POWERBOT_RING_ARIA: tuple[SonarUnit, ...] = (
    *_POWERBOT_FRONT, (0, 0, -180), *_POWERBOT_RIGHT, (0, 0, -180), *_POWERBOT_REAR_RIGHT, (0, 0, -180),
    *_POWERBOT_REAR_LEFT, (0, 0, 0),
)
# MobileSim: the same four placeholders sit on the body's edge and always read the maximum range
_POWERBOT_RING_SIM: tuple[SonarUnit, ...] = (
    *_POWERBOT_FRONT, (333, 0, 0), *_POWERBOT_RIGHT, (0, -278, -90), *_POWERBOT_REAR_RIGHT, (-478, 0, -180),
    *_POWERBOT_REAR_LEFT, (0, 278, 90),
)
_P3_SPEED = (1.0, 1.74)


def _p3dx(subtype: str, dist_conv: float, laser_x: float) -> ModelFacts:
    return ModelFacts(subtype, dist_conv, 1.0, 0.0056, 250, 425, 511, 2200, 500, _P3DX_RING,
                      LaserMount(laser_x, 0, 0), _P3_SPEED, _P3DX_RING, LaserMount(0, 0, 0))


def _p3at(subtype: str, dist_conv: float, laser_x: float) -> ModelFacts:
    return ModelFacts(subtype, dist_conv, 1.0, 0.0034, 500, 505, 626, 1200, 300, _P3AT_RING,
                      LaserMount(laser_x, 0, 0), (0.6, 0.75), _P3AT_RING, LaserMount(125, 0, 0))


def _amigo(subtype: str, dist_conv: float, vel_conv: float, ring: tuple[SonarUnit, ...],
           speed: float) -> ModelFacts:
    return ModelFacts(subtype, dist_conv, vel_conv, 0.011, 180, 279, 330, 1000, 300, ring, None, (speed, 0.87),
                      _AMIGO_RING_SIM, None)


MODEL_FACTS: tuple[ModelFacts, ...] = (
    _p3dx("p3dx", 0.485, 18),
    _p3dx("p3dx-sh", 1.0, 21),
    _p3at("p3at", 0.465, 160),
    _p3at("p3at-sh", 1.0, 125),
    _amigo("amigo", 0.5083, 0.6154, _AMIGO_RING_ARIA, 0.5),
    _amigo("amigo-sh", 1.0, 1.0, _AMIGO_SH_RING_ARIA, 0.75),
    ModelFacts("peoplebot-sh", 1.0, 1.0, 0.006, 340, 425, 513, 2200, 500, _P3DX_RING + _PEOPLEBOT_UPPER,
               LaserMount(21, 0, 0), (0.75, 1.74), _P3DX_RING + _PEOPLEBOT_UPPER[:8], LaserMount(21, 0, 0)),
    ModelFacts("powerbot", 0.5813, 1.0, 0.00373, 550, 680, 911, 2000, 360, _POWERBOT_RING_ARIA,
               LaserMount(251, 0, 0, reverse=True), (2.0, 1.74), _POWERBOT_RING_SIM, LaserMount(251, 0, 0),
               sim_sonar_fixed=(7, 15, 23, 31)),
    ModelFacts("patrolbot-sh", 1.0, 1.0, 0.0056, 250, 425, 510, 2200, 500, _PATROLBOT_RING,
               LaserMount(37, 0, 0, reverse=True), (2.0, 3.49), _PATROLBOT_RING, LaserMount(37, 0, 0, reverse=True)),
)
