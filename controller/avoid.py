"""The mover check (not in the paper; docs/planner.md, "mover check"): does the command keep clear of what moves?

The field of eqs. 5-15 reacts to where obstacle points are now. Against a mover crossing the robot's way
that is too late: at 0.3-0.4 m/s each, the robot meets the mover a second or two after the field first
feels it, and the swept-path copies of ``planner.sweep_points`` only shape the field. This check looks
``horizon`` s ahead instead. Each control cycle, the command the planner wants and a small set of other
commands (a window of (v, ω) the robot can reach) are rolled out: the robot's disc follows the unicycle
model (eq. 4) with v and ω ramping to the command at the robot's accelerations, every moving obstacle point
moves on at its estimated velocity (``ObstacleMemory.points_and_motion``) and every static point stays.

A rollout's *mover penalty* sums, over its samples, how far the disc's edge comes inside ``margin`` of a
moving point, weighted by 1 / (τ + 0.5 s) (a near miss now matters more than one predicted 2 s ahead, where
the velocity estimates are least sure). The wanted command is kept when its mover penalty is zero;
otherwise the command of least total penalty (mover penalty, a large term per sample of the first
``static_horizon`` s in contact with a static point, and a small cost for differing from the wanted command)
is taken. Static points beyond that first second are the field's and the safety cap's business, as always.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller import kernel

__all__ = ["AvoidSettings", "check_command", "compiled_penalty", "radial_at_least", "rollout_penalty",
           "with_reversals"]

FloatArray = NDArray[np.float64]

STATIC_PENALTY = 100.0  # per sample in contact with a static point: worse than any mover near miss
DEVIATION_WEIGHT = 0.02  # penalty per unit of normalized difference from the wanted command
HOLD_FACTOR = 10.0  # ... and this many times that from the check's own previous choice (check_command)


@dataclass(frozen=True, slots=True)
class AvoidSettings:
    """The check's settings; the robot's limits come from ``PlannerConfig``."""

    horizon: float = 2.0  # s, rollout length
    step: float = 0.1  # s, rollout sample spacing
    margin: float = 0.15  # m, edge distance to a moving point that counts as too near
    v_max: float = 0.4  # m/s
    v_reverse: float = 0.25  # m/s, largest backwards speed
    w_max: float = math.radians(100.0)  # rad/s
    accel: float = 0.3  # m/s², translational (both ways)
    rot_accel: float = math.radians(100.0)  # rad/s²
    radius: float = 0.25  # m, the robot's disc
    reach: float = 1.2  # m, static points farther than this from the robot are ignored
    static_horizon: float = 1.0  # s, contact with a static point counts this far into the rollout


def radial_at_least(
    x: float, y: float, points: FloatArray, velocity: FloatArray, rate: FloatArray, rate_min: float
) -> FloatArray:
    """The velocities (M, 2) with, for each point whose approach ``rate`` exceeds ``rate_min``, the component
    towards the robot at (x, y) raised to at least that rate. The approach rate comes from the distance to the
    robot over a quarter of a second (``ObstacleMemory.points_and_motion``) and shows a mover turning back
    within a scan or two; the least-squares velocity lags that by up to a second, and until it catches up a
    mover that reversed at the end of its track would look as if it were still leaving."""
    dx, dy = x - points[:, 0], y - points[:, 1]
    d = np.maximum(np.hypot(dx, dy), 1e-9)
    ux, uy = dx / d, dy / d
    along = velocity[:, 0] * ux + velocity[:, 1] * uy
    add = np.where(rate > rate_min, np.maximum(rate - along, 0.0), 0.0)
    out: FloatArray = velocity + add[:, None] * np.stack((ux, uy), axis=1)
    return out


def with_reversals(x: float, y: float, points: FloatArray, velocity: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The points (M, 2) and velocities (M, 2), then a copy of each point that moves away from the robot at
    (x, y) with its velocity reversed. A mover may turn back (a shuttle does, at the end of its track), and for
    up to a second after that its fitted velocity still points the old way (docs/planner.md, "12 December,
    late"), so the check keeps the robot out of the way it would come back along as well."""
    along = velocity[:, 0] * (x - points[:, 0]) + velocity[:, 1] * (y - points[:, 1])
    away = along < 0.0
    out_pts: FloatArray = np.concatenate((points, points[away]))
    out_vel: FloatArray = np.concatenate((velocity, -velocity[away]))
    return out_pts, out_vel


def _candidates(s: AvoidSettings, v_want: float, w_want: float) -> tuple[FloatArray, FloatArray]:
    """The wanted command first, then a (v, ω) window: 6 speeds from −v_reverse to v_max × 9 turn rates."""
    vs = np.array([-s.v_reverse, 0.0, 0.1, 0.2, 0.3, s.v_max])
    ws = np.linspace(-s.w_max, s.w_max, 9)
    gv, gw = np.meshgrid(vs, ws, indexing="ij")
    cand_v = np.concatenate(([v_want, v_want, 0.0], gv.ravel()))
    cand_w = np.concatenate(([w_want, 0.0, w_want], gw.ravel()))
    return cand_v, cand_w


def rollout_penalty(
    x: float, y: float, theta: float, v0: float, w0: float, cand_v: FloatArray, cand_w: FloatArray,
    movers: FloatArray, mover_vel: FloatArray, statics: FloatArray, s: AvoidSettings,
) -> tuple[FloatArray, FloatArray]:
    """Each candidate command's mover penalty and static penalty (C,) each (the module docstring). ``v0``,
    ``w0``: the robot's speed and turn rate now; ``movers`` (M, 2) with ``mover_vel`` (M, 2); ``statics``
    (N, 2); odometry frame."""
    n = max(1, round(s.horizon / s.step))
    tau = s.step * np.arange(1, n + 1)
    v = v0 + np.clip(cand_v[:, None] - v0, -s.accel * tau, s.accel * tau)  # (C, S)
    w = w0 + np.clip(cand_w[:, None] - w0, -s.rot_accel * tau, s.rot_accel * tau)
    th = theta + np.cumsum(w, axis=1) * s.step
    rx = x + np.cumsum(v * np.cos(th), axis=1) * s.step
    ry = y + np.cumsum(v * np.sin(th), axis=1) * s.step
    penalty = np.zeros(cand_v.shape[0])
    static = np.zeros(cand_v.shape[0])
    if movers.shape[0]:
        qx = movers[:, 0] + mover_vel[:, 0] * tau[:, None]  # (S, M)
        qy = movers[:, 1] + mover_vel[:, 1] * tau[:, None]
        gap = np.hypot(rx[:, :, None] - qx, ry[:, :, None] - qy).min(axis=2) - s.radius  # (C, S)
        weight = 1.0 / (tau + 0.5)
        penalty += (np.maximum(s.margin - gap, 0.0) * weight).sum(axis=1)
    k = max(1, round(s.static_horizon / s.step))
    if statics.shape[0]:
        gap_s = np.hypot(rx[:, :k, None] - statics[:, 0], ry[:, :k, None] - statics[:, 1]).min(axis=2) - s.radius
        static = STATIC_PENALTY * (gap_s < 0.0).sum(axis=1)
    return penalty, static


def compiled_penalty(
    x: float, y: float, theta: float, v0: float, w0: float, cand_v: FloatArray, cand_w: FloatArray,
    movers: FloatArray, mover_vel: FloatArray, statics: FloatArray, s: AvoidSettings,
) -> tuple[FloatArray, FloatArray]:
    """``rollout_penalty`` in compiled loops (``kernel.rollout_penalties``): the same numbers up to rounding."""
    penalty, static = np.zeros(cand_v.shape[0]), np.zeros(cand_v.shape[0])
    n, k = max(1, round(s.horizon / s.step)), max(1, round(s.static_horizon / s.step))
    statics = statics if statics.shape[0] else np.zeros((0, 2))
    kernel.rollout_penalties(
        x, y, theta, v0, w0, np.ascontiguousarray(cand_v), np.ascontiguousarray(cand_w),
        np.ascontiguousarray(movers), np.ascontiguousarray(mover_vel), np.ascontiguousarray(statics), s.step, n,
        k, s.accel, s.rot_accel, s.radius, s.margin, STATIC_PENALTY, penalty, static,
    )
    return penalty, static


def check_command(
    x: float, y: float, theta: float, v0: float, w0: float, v_want: float, w_want: float,
    movers: FloatArray, mover_vel: FloatArray, statics: FloatArray, s: AvoidSettings,
    prefer: tuple[float, float] | None = None, v_limits: tuple[float, float] | None = None,
) -> tuple[float, float] | None:
    """``None`` when the wanted command (``v_want``, ``w_want``) keeps ``margin`` from every moving point over
    the horizon (or nothing moves); else the (v, ω) of least penalty plus deviation cost.

    ``prefer``: the check's own choice of the previous cycle, if it made one. It joins the candidates and the
    deviation is measured from it, at ``HOLD_FACTOR`` times the weight: the check keeps to a way out unless
    another is clearly better, instead of flipping between two of nearly equal penalty (a logged fig6 run
    reversed for two cycles, then turned to dash across in front of the mover, and kept to that).

    ``v_limits``: (lowest, highest) speed the robot may command now (the planner's safety cap backwards and
    forwards); every candidate's v is clipped to them before its rollout, so the check does not choose a dash
    that the cap then turns into a stop in the mover's way (logged in fig6: (0.4 m/s, −1.75 rad/s) chosen,
    0 m/s driven, and the shuttle ran into the robot)."""
    if movers.shape[0] == 0:
        return None
    if statics.shape[0]:
        near = np.hypot(statics[:, 0] - x, statics[:, 1] - y) < s.reach
        statics = statics[near]
    cand_v, cand_w = _candidates(s, v_want, w_want)
    ref_v, ref_w, weight = v_want, w_want, DEVIATION_WEIGHT
    if prefer is not None:
        ref_v, ref_w, weight = prefer[0], prefer[1], HOLD_FACTOR * DEVIATION_WEIGHT
        cand_v, cand_w = np.append(cand_v, ref_v), np.append(cand_w, ref_w)
    if v_limits is not None:
        cand_v = np.clip(cand_v, v_limits[0], v_limits[1])
    penalty, static = compiled_penalty(x, y, theta, v0, w0, cand_v, cand_w, movers, mover_vel, statics, s)
    if penalty[0] <= 0.0:
        return None
    deviation = np.abs(cand_v - ref_v) / s.v_max + 0.5 * np.abs(cand_w - ref_w) / s.w_max
    best = int(np.argmin(penalty + static + weight * deviation))
    return float(cand_v[best]), float(cand_w[best])
