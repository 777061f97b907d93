"""MobileSim's simulated laser: SIM_LRF_* commands, the scan, and the 0x60 / 0x61 packets (MobileSim's
EmulatePioneer.cc, LaserPacketGenerator; ARIA's ArSimulatedLaser.cpp reads them).

A robot whose model carries a laser (``RobotParams.sim_laser``: a SICK LMS-200 on the p3dx, p3at, peoplebot,
powerbot and patrolbot models) sends nothing until the client asks:

* ``SIM_LRF_ENABLE`` 1 starts standard packets (0x60), 2 extended ones (0x61), 0 stops them; the old
  SRISim numbers 35-38 (``LRF_ENABLE``, ``LRF_CFG_START``, ``LRF_CFG_END``, ``LRF_CFG_INC``) that ARIA's
  ``ArSimulatedLaser`` sends do the same (MobileSim accepts them by default);
* ``SIM_LRF_SET_FOV_START`` / ``_END`` set the scan's limits in degrees; MobileSim only scans symmetrically,
  so the field of view is ``| |end + 360| - |start + 360| |`` and the readings run right to left when
  ``end < start``;
* ``SIM_LRF_SET_RES`` sets the step in hundredths of a degree; the scan then has
  ``ceil(ceil(fov) / step) + 1`` readings (0 for a step of 0), at most ``MAX_SAMPLES`` = 1024, the most Stage's
  laser model holds (``STG_LASER_SAMPLES_MAX`` in Stage's model_laser.c): a client that asks for a finer step or
  a wider field gets 1024 readings over the field, not a sweep whose count overflows its packets' 16-bit fields.

The scan (Stage's laser model): reading ``k`` of ``n`` is taken at ``-fov/2 + k·fov/n`` from the laser's axis
(so a 181-reading 180° scan ends at +89.0°, not +90°), each with its own uniform angle error (±0.0007 rad), from
the laser's mount on the robot, against what the sonar sees (``World.cast_rays``); no hit reads the maximum
range (32.767 m), a hit gets uniform range noise (±5 mm) and is truncated to whole mm. Reflectance is 0:
nothing in this world is a reflector.

Rate: a full sweep after every SIP, at most 32 readings per packet (a 181-reading sweep is 6 packets).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from arcos.packets import ExtendedLaserPacket, LaserPacket
from arcos.params import LaserSpec

__all__ = [
    "MAX_READINGS_PER_PACKET", "MAX_SAMPLES", "LaserConfig", "LaserStream", "laser_packets", "sample_count", "scan_mm",
]

FloatArray = npt.NDArray[np.float64]
RayCast = Callable[[FloatArray, FloatArray, FloatArray], FloatArray]  # (ox, oy, angle) -> distance, m
MAX_READINGS_PER_PACKET = 32
MAX_SAMPLES = 1024  # readings per sweep at most (Stage's laser model)


def sample_count(fov_deg: float, resolution_deg: float) -> int:
    """MobileSim's reading count for a field of view and a step (module docstring)."""
    if resolution_deg <= 0.0:
        return 0
    return min(math.ceil(math.ceil(fov_deg) / resolution_deg) + 1, MAX_SAMPLES)


@dataclass(frozen=True, slots=True)
class LaserConfig:
    """What the client has set: the limits (deg), the step (deg) and the packet format."""

    start_deg: float = -90.0
    end_deg: float = 90.0
    resolution_deg: float = 1.0
    reverse: bool = False
    samples: int = 181

    @property
    def fov_deg(self) -> float:
        return abs(abs(self.end_deg + 360.0) - abs(self.start_deg + 360.0))

    def with_limits(self, start_deg: float, end_deg: float) -> LaserConfig:
        return replace(self, start_deg=start_deg, end_deg=end_deg, reverse=end_deg < start_deg)

    def with_resolution(self, resolution_deg: float) -> LaserConfig:
        return replace(self, resolution_deg=resolution_deg, samples=sample_count(self.fov_deg, resolution_deg))


def scan_mm(cast: RayCast, pose: tuple[float, float, float], spec: LaserSpec, cfg: LaserConfig,
            rng: np.random.Generator | None) -> list[int]:
    """One sweep in scan order, mm. ``cast(ox, oy, angles)`` returns hit distances (m, ``inf`` for none)."""
    n = cfg.samples
    if n <= 0:
        return []
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    lx, ly = x + c * spec.x - s * spec.y, y + s * spec.x + c * spec.y
    fov = math.radians(cfg.fov_deg)
    bearing: FloatArray = th + spec.th - fov / 2.0 + np.arange(n, dtype=np.float64) * (fov / n)
    if rng is not None and spec.angle_noise > 0.0:
        bearing = bearing + rng.uniform(-spec.angle_noise, spec.angle_noise, n)
    dist: FloatArray = np.asarray(cast(np.full(n, lx), np.full(n, ly), bearing), dtype=np.float64)
    hit = dist < spec.max_range
    rng_m = np.where(hit, np.maximum(dist, spec.min_range), spec.max_range)
    if rng is not None and spec.range_noise > 0.0:
        rng_m = rng_m + np.where(hit, rng.uniform(-spec.range_noise, spec.range_noise, n), 0.0)
    mm = np.clip(rng_m * 1000.0, 0.0, 65535.0).astype(np.int64)  # truncated, as Stage records it
    ordered = mm[::-1] if cfg.reverse else mm
    return [int(v) for v in ordered]


def laser_packets(readings: list[int], *, extended: bool, odometry_mm_deg: tuple[int, int, int]
                  ) -> list[LaserPacket | ExtendedLaserPacket]:
    """A sweep split into packets of at most 32 readings (as MobileSim sends them); 0x60 carries the robot's
    pose (mm, mm, deg)."""
    total = len(readings)
    out: list[LaserPacket | ExtendedLaserPacket] = []
    for first in range(0, total, MAX_READINGS_PER_PACKET):
        chunk = readings[first : first + MAX_READINGS_PER_PACKET]
        if extended:
            out.append(ExtendedLaserPacket(total, first, tuple((r, 0) for r in chunk), device=0, flags=0))
        else:
            px, py, pth = odometry_mm_deg
            out.append(LaserPacket(px, py, pth, total, first, tuple(chunk)))
    return out


class LaserStream:
    """One session's laser: the client's settings and whether packets flow (module docstring)."""

    def __init__(self, spec: LaserSpec | None) -> None:
        self.spec = spec
        self.config = LaserConfig(reverse=spec.reverse if spec is not None else False)
        self.mode = 0  # 0 off, 1 standard packets, 2 extended

    @property
    def active(self) -> bool:
        return self.spec is not None and self.mode != 0

    def enable(self, value: int) -> None:
        """SIM_LRF_ENABLE (230) or LRF_ENABLE (35)."""
        self.mode = 0 if value == 0 else (2 if value == 2 else 1)

    def set_start(self, deg: int) -> None:
        self.config = self.config.with_limits(float(deg), self.config.end_deg)

    def set_end(self, deg: int) -> None:
        self.config = self.config.with_limits(self.config.start_deg, float(deg))

    def set_resolution(self, hundredths: int) -> None:
        """SIM_LRF_SET_RES (233) or LRF_CFG_INC (38): hundredths of a degree (MobileSim divides by 100)."""
        self.config = self.config.with_resolution(abs(hundredths) / 100.0)
