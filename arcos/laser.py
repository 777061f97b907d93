"""Laser sweeps from MobileSim's 0x60 / 0x61 packets, in SI units (MobileSim's EmulatePioneer.cc, ARIA's
ArSimulatedLaser.cpp). Sans-IO.

A sweep of ``total`` readings arrives as packets of at most 32 readings each, in order of their first index,
right after a SIP. ``ScanAssembler.feed(packet, now)`` collects them and returns the finished
:class:`LaserScan` when the packet that completes the sweep arrives (a packet whose first index is 0 starts
a new sweep and drops an unfinished one, which is counted).

Angles. MobileSim takes reading ``k`` of ``n`` at ``start + k·(end − start)/n`` (its laser splits the field of
view into ``n`` equal steps, so a 181-reading 180° sweep ends at +89.0°; a sweep with ``end < start`` runs the
same angles backwards, from ``start + (end − start)/n``); ARIA's own ``ArSimulatedLaser`` assumes
``start + k·increment``, which ends at +90°. The scan gives the simulator's angles. The angles are
in the laser's frame; ``points_robot`` places the hits in the robot frame with the laser's mount from the
model's parameters (ARIA's LaserX/LaserY/LaserTh). A reading at or beyond ``max_range`` is "nothing seen".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from arcos.packets import ExtendedLaserPacket, LaserPacket
from arcos.params import LaserSpec

__all__ = ["LaserScan", "ScanAssembler"]


@dataclass(frozen=True, slots=True)
class LaserScan:
    """One finished sweep: ranges (m) and angles (rad, laser frame), in scan order; ``received_at`` is the clock
    time of its last packet; ``reflectance`` is per reading (0x61 only, else zeros)."""

    ranges: tuple[float, ...]
    angles: tuple[float, ...]
    reflectance: tuple[int, ...]
    received_at: float
    max_range: float
    mount: LaserSpec | None = None

    def hits(self) -> list[int]:
        """Indices of the readings that saw something (below the maximum range)."""
        return [k for k, r in enumerate(self.ranges) if r < self.max_range - 1e-6]

    def points_robot(self) -> list[tuple[float, float]]:
        """The hits as (x, y) in the robot frame, through the laser's mount (origin and heading of the laser
        frame; none given: at the robot's centre, facing forward)."""
        mx, my, mth = (self.mount.x, self.mount.y, self.mount.th) if self.mount is not None else (0.0, 0.0, 0.0)
        out = []
        for k in self.hits():
            a = mth + self.angles[k]
            out.append((mx + self.ranges[k] * math.cos(a), my + self.ranges[k] * math.sin(a)))
        return out


class ScanAssembler:
    """Packets in, finished sweeps out (module docstring). ``start_deg``/``end_deg`` are the limits the client
    asked for (MobileSim's defaults: -90, +90)."""

    def __init__(self, *, start_deg: float = -90.0, end_deg: float = 90.0, max_range: float = 32.767,
                 mount: LaserSpec | None = None) -> None:
        self.start_deg = start_deg
        self.end_deg = end_deg
        self.max_range = max_range
        self.mount = mount
        self.incomplete = 0  # sweeps dropped unfinished
        self._total = 0
        self._ranges: list[int] = []
        self._refl: list[int] = []

    def feed(self, p: LaserPacket | ExtendedLaserPacket, now: float) -> LaserScan | None:
        if isinstance(p, LaserPacket):
            ranges, refl = list(p.ranges), [0] * len(p.ranges)
        else:
            ranges, refl = [r for r, _ in p.readings], [f for _, f in p.readings]
        if p.first == 0:
            if self._ranges:
                self.incomplete += 1
            self._total, self._ranges, self._refl = p.total, [], []
        if p.total != self._total or p.first != len(self._ranges):
            if self._ranges:
                self.incomplete += 1
            self._ranges, self._refl = [], []
            return None
        self._ranges += ranges
        self._refl += refl
        if len(self._ranges) < self._total:
            return None
        scan = self._finish(now)
        self._ranges, self._refl = [], []
        return scan

    def _finish(self, now: float) -> LaserScan:
        n = self._total
        lo, hi = sorted((self.start_deg, self.end_deg))
        step = (hi - lo) / n if n else 0.0
        order = range(n) if self.start_deg <= self.end_deg else range(n - 1, -1, -1)
        angles = tuple(math.radians(lo + k * step) for k in order)
        ranges = tuple(r / 1000.0 for r in self._ranges[:n])
        return LaserScan(ranges, angles, tuple(self._refl[:n]), now, self.max_range, self.mount)
