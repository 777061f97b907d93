"""Dead and stuck sonar transducers: flagged, their readings ignored, their sector treated as blind (not in the
paper; docs/planner.md, "Dead transducers").

``SonarHealth.update`` takes every SIP's readings (one per transducer, nan where the SIP brought none) with the
odometric motion since the previous SIP. A transducer is flagged

* ``DEAD`` when it has read the maximum range for ``flag_s`` while the robot travelled ``move_m`` or turned
  ``turn_rad``, and each of its two neighbours on the ring (the transducers nearest in angle) had an echo within
  ``neighbour_range`` in ``neighbour_share`` of those readings: its neighbours see things it should see too;
* ``STUCK`` when it has read the same range (within ``stuck_tolerance``) for ``flag_s`` while the robot travelled
  or turned as much, and a neighbour's echoes (not its maximum-range readings: an echo running off the end of
  a wall is no change of range) meanwhile spread over ``neighbour_change`` or more. The
  neighbour test keeps a wall parallel to the robot's path from flagging: every transducer that sees such a wall
  reads a constant range, its neighbours too.

A flag is lifted by the first reading that breaks it (an echo from a dead-flagged one, another range from a
stuck-flagged one). The control loop drops a flagged transducer's readings (its echoes and its free-space ray,
which would otherwise wipe real obstacles from the memory) and the safety cap (``blind_points``) sees an
obstacle ``blind_range`` from the transducer across its sector: where the robot drives into a blind sector it
drives at the speed that stops it within that distance (0.27 m/s for a P3-DX's front transducer at 0.3 m), and a
blind sector beside or behind it does not slow it. Against capping every heading, this keeps a robot with one
dead side transducer at full speed, and against a phantom in the field, it does not push the robot away from a
place where nothing was seen.

Readings are taken in the robot frame; ``angles`` are the transducers' axes (rad), as ARIA's ``SonarUnit`` lists
them (the connected model's ``sonar_poses``). No I/O, no clock: times are the caller's.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["SonarFault", "SonarHealth", "SonarHealthSettings", "blind_points", "ring_neighbours"]

FloatArray = NDArray[np.float64]


class SonarFault(enum.IntEnum):
    """What a transducer is flagged as."""

    NONE = 0
    DEAD = 1  # always the maximum range
    STUCK = 2  # always the same range


@dataclass(frozen=True, slots=True)
class SonarHealthSettings:
    """The flags' tests and the blind sector's distance (``sonar_health.*``)."""

    enabled: bool = True
    flag_s: float = 1.8  # s a dead or stuck streak lasts before it is flagged
    move_m: float = 0.3  # m travelled, or
    turn_rad: float = 0.2  # rad turned during the streak
    neighbour_range: float = 1.5  # m, a neighbour's echo this near sees something
    neighbour_share: float = 0.95  # of the streak's readings in which each neighbour had such an echo (dead)
    stuck_tolerance: float = 0.002  # m, a reading this close to the streak's first is the same (stuck)
    neighbour_change: float = 0.05  # m, a stuck one's neighbour's readings spread at least this much
    blind_range: float = 0.3  # m from a flagged transducer, the safety cap sees an obstacle across its sector

    def __post_init__(self) -> None:
        for name in ("flag_s", "neighbour_range", "blind_range"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"sonar_health.{name} must be positive, got {getattr(self, name)}")
        if self.move_m < 0.0 or self.turn_rad < 0.0 or self.stuck_tolerance < 0.0 or self.neighbour_change < 0.0:
            raise ValueError("sonar_health's distances and angles must be >= 0")
        if not 0.0 <= self.neighbour_share <= 1.0:
            raise ValueError(f"sonar_health.neighbour_share must be in [0, 1], got {self.neighbour_share}")


def ring_neighbours(angles: FloatArray) -> NDArray[np.int64]:
    """(S, 2): each transducer's two neighbours, the transducers nearest in angle on either side."""
    a = np.asarray(angles, dtype=np.float64)
    d = np.angle(np.exp(1j * (a[None, :] - a[:, None])))  # d[i, j]: j's angle from i's, (-π, π]
    left = np.where(d > 0.0, d, np.inf)
    right = np.where(d < 0.0, -d, np.inf)
    return np.stack((left.argmin(axis=1), right.argmin(axis=1)), axis=1).astype(np.int64)


class SonarHealth:
    """The flags of one ring (module docstring)."""

    def __init__(self, settings: SonarHealthSettings, angles: FloatArray) -> None:
        self.settings = settings
        n = len(angles)
        self.neighbours = ring_neighbours(angles)
        self.flagged = np.zeros(n, dtype=np.int64)  # SonarFault per transducer
        self.events: list[tuple[int, SonarFault, float]] = []  # (transducer, fault, time) of every flag raised
        self._kind = np.zeros(n, dtype=np.int64)  # the streak's SonarFault (NONE: no streak)
        self._start = np.zeros(n)
        self._value = np.zeros(n)
        self._motion = np.zeros((n, 2))  # travelled, turned in the streak
        self._count = np.zeros(n, dtype=np.int64)
        self._hits = np.zeros((n, 2), dtype=np.int64)  # readings in which each neighbour had a near echo
        self._spread = np.zeros((n, 2, 2))  # each neighbour's lowest and highest reading in the streak

    def update(self, t: float, ranges: FloatArray, at_max: NDArray[np.bool_], travelled: float,
               turned: float) -> None:
        """One SIP's readings at ``t`` (m, nan where none came; ``at_max``: a reading at the maximum range) after
        the robot travelled ``travelled`` m and turned ``turned`` rad since the previous one."""
        if not self.settings.enabled:
            return
        for i in range(len(ranges)):
            if not math.isnan(ranges[i]):
                self._reading(i, t, ranges, at_max, travelled, abs(turned))

    def _reading(self, i: int, t: float, ranges: FloatArray, at_max: NDArray[np.bool_], travelled: float,
                 turned: float) -> None:
        s = self.settings
        r = float(ranges[i])
        kind = SonarFault.DEAD if at_max[i] else SonarFault.STUCK
        if kind != self._kind[i] or (kind is SonarFault.STUCK and abs(r - self._value[i]) > s.stuck_tolerance):
            if self.flagged[i] != SonarFault.NONE:
                self.flagged[i] = SonarFault.NONE  # the reading that breaks the streak lifts the flag
            self._kind[i], self._start[i], self._value[i] = kind, t, r
            self._motion[i] = 0.0
            self._count[i] = 0
            self._hits[i] = 0
            self._spread[i, :, 0], self._spread[i, :, 1] = np.inf, -np.inf
        else:
            self._motion[i] += (travelled, turned)
        self._count[i] += 1
        for k, j in enumerate(self.neighbours[i]):
            rj = float(ranges[j])
            if math.isnan(rj):
                continue
            if at_max[j]:
                continue
            self._hits[i, k] += int(rj <= s.neighbour_range)
            self._spread[i, k] = (min(self._spread[i, k, 0], rj), max(self._spread[i, k, 1], rj))
        if self.flagged[i] == SonarFault.NONE and self._suspect(i, t, kind):
            self.flagged[i] = kind
            self.events.append((i, kind, t))

    def _suspect(self, i: int, t: float, kind: SonarFault) -> bool:
        s = self.settings
        moved, turned = self._motion[i]
        if t - self._start[i] < s.flag_s or not (moved >= s.move_m or turned >= s.turn_rad):
            return False
        if kind is SonarFault.DEAD:
            return bool((self._hits[i] >= s.neighbour_share * self._count[i]).all())
        spread = self._spread[i, :, 1] - self._spread[i, :, 0]
        return bool((spread >= s.neighbour_change).any())


def blind_points(pose: tuple[float, float, float], mounts: FloatArray, flagged: NDArray[np.bool_],
                 neighbours: NDArray[np.int64], distance: float) -> FloatArray:
    """(K, 2), odometry frame: for each flagged transducer (``mounts`` (S, 3): x, y, axis in the robot frame), three
    points ``distance`` from it, on its axis and halfway to each neighbour's axis: its blind sector as the
    safety cap sees it."""
    idx = np.flatnonzero(flagged)
    if not idx.size:
        return np.zeros((0, 2))
    x, y, th = pose
    a = mounts[:, 2]
    out = []
    for i in idx:
        half = [0.5 * float(np.angle(np.exp(1j * (a[j] - a[i])))) for j in neighbours[i]]
        for da in (0.0, *half):
            ang = a[i] + da
            px, py = mounts[i, 0] + distance * math.cos(ang), mounts[i, 1] + distance * math.sin(ang)
            out.append((x + math.cos(th) * px - math.sin(th) * py, y + math.sin(th) * px + math.cos(th) * py))
    return np.array(out, dtype=np.float64)
