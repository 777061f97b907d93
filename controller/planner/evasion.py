"""The evasive move: step out of the way of something that comes at the robot (not in the paper;
docs/planner.md, "Evasion").

The field of eqs. 5-15 turns the robot away from what is near; against a mover that comes from beside or
behind, turning is too slow. ``evasive_command`` drives the robot along its own axis, forwards or backwards,
away from the threats; ``Evasion`` holds the move with hysteresis and caps its speed so the way out is free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller.planner.field import FieldSettings, angular_velocity
from controller.planner.safety import SafetySettings, safe_speed
from numerics.angles import wrap_angles

__all__ = ["Evasion", "EvasionSettings", "evasive_command"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class EvasionSettings:
    """When the evasive move starts, how long it lasts."""

    enabled: bool = True
    danger_radius: float = 0.35  # m, edge distance of a (predicted) approaching point that triggers it
    rate: float = 0.10  # m/s, only a point approaching at least this fast is evaded ...
    yield_margin: float = 0.05  # m/s, ... and faster than the robot itself closes on it, by this much
    release: float = 0.10  # m, hysteresis: while evading, the danger radius grows by this much
    hold: float = 0.6  # s, the move (and its direction) is held this long after the last trigger

    def __post_init__(self) -> None:
        if self.danger_radius < 0.0 or self.release < 0.0 or self.hold < 0.0:
            raise ValueError("danger_radius, release and hold must be non-negative")


def evasive_command(
    x: float, y: float, theta: float, v_measured: float, points: FloatArray, rate: FloatArray,
    settings: EvasionSettings, field: FieldSettings, v_reverse: float, *, radius: float | None = None,
    sign: float = 0.0,
) -> tuple[float, float, float] | None:
    """The evasive move: ``None`` unless a threat is within ``radius`` (default ``danger_radius``) of the
    robot's edge.

    A threat is a (predicted) point approaching at ``settings.rate`` or faster, and by ``yield_margin`` faster
    than the robot's own motion closes on it (``v_measured · cos θ``, θ of eq. 15). The approach rate is
    measured from the robot's current position (``ObstacleMemory.points_and_motion``), so it is the point's
    own motion: two robots meeting head-on, both stopped by the safety cap, do not take turns at evading.

    The escape direction ``e`` is the sum of the unit vectors from the threats to the robot, weighted by
    1 / edge distance. The robot moves along its own axis (it needs no turn to start): forwards at ``v_max``
    when ``e`` has a forward component, backwards at ``v_reverse`` when it points behind, and along its
    current motion when ``e`` is nearly square to the heading. ``sign`` (±1) forces the direction of a
    latched evasion (0: choose). ω turns the axis of motion towards ``e`` (eq. 6's form, clamped like the
    field's ω). Returns ``(v, ω, sign)``; the caller applies the stopping-distance cap.
    """
    r = settings.danger_radius if radius is None else radius
    dx, dy = x - points[:, 0], y - points[:, 1]
    d = np.hypot(dx, dy)
    gap = d - field.r_r
    safe_d = np.maximum(d, 1e-6)
    cos_theta = -(dx * math.cos(theta) + dy * math.sin(theta)) / safe_d  # eq. 15, cos θ of each point
    closing = v_measured * cos_theta  # how fast the robot's own motion closes on each point
    danger = (rate >= settings.rate) & (rate > closing + settings.yield_margin) & (gap < r)
    if not danger.any():
        return None
    wgt = 1.0 / np.maximum(gap[danger], 0.02)
    ex = float((dx[danger] / safe_d[danger] * wgt).sum())
    ey = float((dy[danger] / safe_d[danger] * wgt).sum())
    along = ex * math.cos(theta) + ey * math.sin(theta)
    norm = math.hypot(ex, ey)
    if norm == 0.0:
        return None
    if sign == 0.0:
        clear_cut = abs(along) > 0.3 * norm
        sign = (1.0 if along > 0.0 else -1.0) if clear_cut else (-1.0 if v_measured < -0.02 else 1.0)
    target = math.atan2(sign * ey, sign * ex)
    err = float(wrap_angles(target - theta))
    w = float(angular_velocity(np.array([err]), field.dt, field.w_max, field.rot_decel)[0])
    v = field.v_max if sign > 0.0 else -v_reverse
    return v, w, sign


class Evasion:
    """The evasion stage with its state: triggered inside ``danger_radius``, kept while a threat stays inside
    ``danger_radius + release``, and held (with its direction) ``hold`` s after the last trigger."""

    __slots__ = ("_field", "_left", "_sign", "cycle", "decel", "safety", "settings", "v_reverse")

    def __init__(self, settings: EvasionSettings, field: FieldSettings, safety: SafetySettings | None,
                 v_reverse: float, decel: float, cycle: float) -> None:
        self.settings = settings
        self.safety = safety  # None: no stopping-distance cap on the move
        self.v_reverse = v_reverse
        self.decel = decel
        self.cycle = cycle
        self._field = field
        self._sign = 0.0  # direction of a held evasion (+1 forwards, −1 backwards), 0 none
        self._left = 0.0  # s the evasion is still held without a new trigger

    def reset(self) -> None:
        self._sign = 0.0
        self._left = 0.0

    def command(
        self, x: float, y: float, theta: float, v_measured: float, points: FloatArray, rate: FloatArray | None,
    ) -> tuple[float, float] | None:
        """This cycle's evasive (v, ω) before the cap, or None (no threat and no move held)."""
        s = self.settings
        cmd = None
        if rate is not None:
            radius = s.danger_radius + (s.release if self._sign != 0.0 else 0.0)
            cmd = evasive_command(x, y, theta, v_measured, points, rate, s, self._field, self.v_reverse,
                                  radius=radius, sign=self._sign)
        if cmd is not None:
            self._sign = cmd[2]
            self._left = s.hold
            return cmd[0], cmd[1]
        if self._sign == 0.0:
            return None
        self._left -= self.cycle
        if self._left <= 0.0:
            self._sign = 0.0
            return None
        return (self._field.v_max if self._sign > 0.0 else -self.v_reverse), 0.0

    def capped(self, v: float, w: float, v_field: float, x: float, y: float, theta: float, seen: FloatArray,
               w_measured: float | None) -> float:
        """The move's v capped so the robot can stop short of the points ``seen`` (where things are now) along
        its straight corridor and the arcs of its command ``w`` and of its measured turn ``w_measured`` (its
        turn rate changes at the rotational deceleration at most); the other direction when this one is
        blocked (below 0.05 m/s) and the other is freer."""
        if self.safety is None:
            return v
        arcs = [w] + ([] if w_measured is None else [w_measured])
        v = self._cap(v, x, y, theta, seen, arcs)
        other = self._cap(-self.v_reverse if v_field >= 0.0 and v >= 0.0 else self._field.v_max,
                          x, y, theta, seen, arcs)
        if abs(v) < 0.05 and abs(other) > abs(v):
            v = other
        return v

    def _cap(self, v: float, x: float, y: float, theta: float, seen: FloatArray, arcs: list[float]) -> float:
        assert self.safety is not None
        r = self._field.r_r
        return min((safe_speed(v, x, y, theta, seen, self.safety, r, self.decel, w=w) for w in arcs), key=abs)
