"""The Dynamic Variable Speed Force Field (DVSF², paper §III-B, eqs. 5-15).

One pure function per equation group, the paper's symbols in the names. Everything is vectorized:

- per-particle quantities (the parameters ``k_r, k_v, k_f, Q, k_dmin`` of eq. 19 and the results) are arrays
  shaped ``(P,)``;
- per-obstacle-point quantities that do not depend on the parameters (distances, bearings, directions) are
  ``(M,)`` or ``(M, 2)``;
- quantities that depend on both (``D_max``, ``D_min``, ``|F_rep,j|``) are ``(P, M)``.

A single robot pose is a scalar ``(x, y, θ_t)``. SI units throughout (m, m/s, rad, rad/s); forces are the
paper's dimensionless virtual forces.

Choices where the paper is silent (see docs/planner.md):

- eq. 14 uses ``max(|v_r|, v_floor)`` and eq. 13 is floored at ``d_max_floor`` so a stopped robot still has
  a field (otherwise ``E_r = 0`` makes ``D_max = 0`` and it feels nothing), and ``E_r`` is clipped at
  ``e_r_max`` (0.95 by default) so eq. 13 stays finite and positive;
- ``D_j`` is the distance from ``A_j`` to the robot's edge, ``|A_j − p| − R_r``; it may be negative (a point
  inside the robot's disc), which falls into the ``F_max`` branch of eq. 11;
- the angle of eq. 6 is wrapped to (−π, π] and ω is clamped to the rotational limit; optionally also to
  ``sqrt(2·α·|Δθ|)`` so the robot can brake its rotation at the wanted heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from numerics.angles import wrap_angles

__all__ = [
    "K_DMIN",
    "K_F",
    "K_R",
    "K_V",
    "FieldSettings",
    "ObstacleGeometry",
    "Q",
    "angular_velocity",
    "attractive_force",
    "d_max",
    "d_min",
    "direction_floor",
    "e_r",
    "edge_distance",
    "escape_force",
    "field_control",
    "field_force",
    "heading_error",
    "heading_slowdown",
    "linear_velocity",
    "obstacle_geometry",
    "repulsive_directions",
    "repulsive_magnitude",
    "total_force",
]

FloatArray = NDArray[np.float64]

#: Column order of a parameter vector X (eq. 19).
K_R, K_V, K_F, Q, K_DMIN = range(5)


def attractive_force(q: FloatArray, x: float, y: float, x_tg: float, y_tg: float) -> FloatArray:
    """Eqs. 8-9: ``|F_att| = Q``, direction ``atan2(y_tg − y_t, x_tg − x_t)``. Returns ``(P, 2)``.

    At the goal itself the direction is undefined; the force is then zero.
    """
    dx, dy = x_tg - x, y_tg - y
    dist = math.hypot(dx, dy)
    q = np.asarray(q, dtype=np.float64)
    if dist == 0.0:
        return np.zeros((q.shape[0], 2))
    out: FloatArray = np.multiply.outer(q, np.array([dx / dist, dy / dist]))
    return out


def e_r(
    v_r: float, v_max: float, k_v: FloatArray, v_floor: float = 0.0, e_r_max: float = 0.95
) -> FloatArray:
    """Eq. 14: ``E_r = v_r / (v_max · k_v)`` with ``v_r = max(|v_r|, v_floor)``, clipped to ``e_r_max < 1``.

    The paper requires ``0 ≤ E_r < 1``; the clip enforces it whatever ``k_v`` the PSO tries, and the floor
    keeps a stopped robot's field from vanishing. Shape of ``k_v``.
    """
    speed = max(abs(v_r), v_floor)
    out: FloatArray = np.minimum(speed / (v_max * np.asarray(k_v, dtype=np.float64)), e_r_max)
    return out


def d_max(
    k_r: FloatArray, e_r_: FloatArray, r_r: float, cos_theta: FloatArray, floor: float = 0.0,
    floor_side: float | None = None,
) -> FloatArray:
    """Eq. 13: ``D_max = k_r · E_r · R_r / (1 − E_r · cos θ)``, at least ``floor``.

    ``k_r``, ``e_r_`` are ``(P,)``, ``cos_theta`` is ``(M,)`` (θ of eq. 15); the result is ``(P, M)``. With
    ``E_r < 1`` the denominator is positive, so ``D_max ≥ 0``: the field is an ellipse-like lobe stretched
    ahead of the robot (θ = 0) and shortest behind it (θ = π). ``floor`` (the planner uses 0.25 m) keeps a
    slow or stopped robot's field from shrinking below the distance at which the safety cap stops it;
    with ``floor_side`` the floor depends on the bearing (``direction_floor``).
    """
    num = (np.asarray(k_r) * np.asarray(e_r_) * r_r)[:, None]
    out: FloatArray = num / (1.0 - np.multiply.outer(e_r_, cos_theta))
    if floor_side is not None and floor_side != floor:
        np.maximum(out, direction_floor(cos_theta, floor, floor_side)[None, :], out=out)
    elif floor > 0.0:
        np.maximum(out, floor, out=out)
    return out


def direction_floor(cos_theta: FloatArray, ahead: float, side: float) -> FloatArray:
    """Not in the paper: the floor of eq. 13 by bearing, ``side + (ahead − side) · max(cos θ, 0)``.

    ``ahead`` straight ahead (θ = 0), ``side`` at and behind the beam (|θ| ≥ 90°). Eq. 13's lobe is longest
    ahead and shortest behind (θ = π: ``k_r E_r R_r / (1 + E_r)`` < R_r): a floor of ``side`` keeps a
    bubble beside and behind the robot, where movers and other robots come from. ``(M,)``.
    """
    out: FloatArray = side + (ahead - side) * np.maximum(np.asarray(cos_theta, dtype=np.float64), 0.0)
    return out


def d_min(k_dmin: FloatArray, d_max_: FloatArray) -> FloatArray:
    """Eq. 12: ``D_min = k_dmin · D_max`` with ``0 < k_dmin < 1``; ``k_dmin`` ``(P,)``, ``D_max`` ``(P, M)``."""
    out: FloatArray = np.asarray(k_dmin)[:, None] * d_max_
    return out


def edge_distance(centre_distance: FloatArray, r_r: float) -> FloatArray:
    """``D_j`` of eq. 11: the distance from ``A_j`` to the robot's edge, ``|A_j − p| − R_r``."""
    out: FloatArray = np.asarray(centre_distance) - r_r
    return out


def repulsive_magnitude(
    d_j: FloatArray, d_max_: FloatArray, d_min_: FloatArray, k_f: FloatArray, f_max: float
) -> FloatArray:
    """Eq. 11, the banded magnitude ``|F_rep,j|``; result ``(P, M)``.

    - ``0`` if ``D_j > D_max``;
    - ``k_f · (D_max − D_j) / (D_max − D_min)`` if ``D_min ≤ D_j ≤ D_max`` (``k_f`` at ``D_min``, 0 at ``D_max``);
    - ``F_max`` otherwise (``D_j < D_min``).

    Where ``D_max = D_min`` (both 0: a stopped robot without ``v_floor``) there is no band: ``F_max`` for a
    point inside the robot's disc, 0 elsewhere.
    """
    width = d_max_ - d_min_
    beyond = np.where(d_j < d_max_, np.inf, -np.inf)  # D_max = D_min (v_floor 0, a stopped robot): no band
    ratio = np.divide(d_max_ - d_j, width, out=beyond, where=width > 0.0)
    band = np.asarray(k_f)[:, None] * np.maximum(ratio, 0.0)
    out: FloatArray = np.where(ratio > 1.0, f_max, band)
    return out


def repulsive_directions(x: float, y: float, points: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Eq. 10: unit vectors from each ``A_j`` towards the robot, ``atan2(y_t − y_A, x_t − x_A)``.

    Returns ``(units (M, 2), centre distances (M,))``. A point exactly at the robot's centre has no
    direction; its unit vector is zero.
    """
    away = np.array([x, y]) - points
    dist = np.hypot(away[:, 0], away[:, 1])
    safe = np.where(dist > 0.0, dist, 1.0)
    units: FloatArray = away / safe[:, None]
    return units, dist


def total_force(f_att: FloatArray, magnitude: FloatArray, units: FloatArray) -> FloatArray:
    """Eq. 5: ``F_total = F_att + Σ_j F_rep,j`` with ``F_rep,j = |F_rep,j| · u_j``; ``(P, 2)``."""
    out: FloatArray = f_att + magnitude @ units
    return out


def escape_force(
    f_att: FloatArray, f_rep: FloatArray, side: float, away: float = 0.25
) -> tuple[FloatArray, FloatArray]:
    """Local-minimum escape (not in the paper): where ``F_total · F_att < 0``, slide along the obstacle.

    When the repulsion ``F_rep = Σ_j F_rep,j`` (P, 2) overwhelms the attraction so that ``F_total`` points away
    from the goal (the robot facing a wall between it and the goal), eq. 5 alone makes it turn back and
    forth in front of the obstacle. There the direction of ``F_total`` is replaced by ``t + away · r``, ``r``
    the unit of ``F_rep`` and ``t`` the obstacle's tangent (``r`` turned by +90° for ``side = +1``, −90° for
    ``side = −1``): the robot moves along the obstacle, drifting slightly away from it (14° for 0.25).
    ``side = 0`` picks, per particle, the tangent that has a positive component towards the goal (left on a
    tie); the planner then latches that side so the robot does not dither between the two ends of the obstacle.

    Returns ``(F_total (P, 2), side used (P,))``, side 0 where the escape is not active.
    """
    f_tot = f_att + f_rep
    active = (f_tot * f_att).sum(axis=1) < 0.0
    if not active.any():
        return f_tot, np.zeros(f_rep.shape[0])
    rx, ry = f_rep[:, 0], f_rep[:, 1]
    if side == 0.0:
        cross = rx * f_att[:, 1] - ry * f_att[:, 0]
        sides = np.where(cross < 0.0, -1.0, 1.0)
    else:
        sides = np.full(f_rep.shape[0], float(np.sign(side)))
    sides = np.where(active, sides, 0.0)
    rep_norm = np.hypot(rx, ry)
    ux = rx / np.where(rep_norm > 0.0, rep_norm, 1.0)
    uy = ry / np.where(rep_norm > 0.0, rep_norm, 1.0)
    escape = np.stack((-uy * sides + away * ux, ux * sides + away * uy), axis=1)
    out: FloatArray = np.where(active[:, None], escape, f_tot)
    return out, sides


def heading_error(f_total: FloatArray, theta_t: float) -> FloatArray:
    """The angle of eq. 6's numerator, ``wrap(∠F_total − θ_t)`` in (−π, π]; 0 where ``F_total = 0``. ``(P,)``."""
    fx, fy = f_total[..., 0], f_total[..., 1]
    err = wrap_angles(np.arctan2(fy, fx) - theta_t)
    out: FloatArray = np.where((fx == 0.0) & (fy == 0.0), 0.0, err)
    return out


def angular_velocity(err: FloatArray, dt: float, w_max: float, rot_decel: float | None = None) -> FloatArray:
    """Eq. 6: ``ω = wrap(∠F_total − θ_t) / Δt`` (``err`` from ``heading_error``), clamped to ``|ω| ≤ w_max``.

    With ``Δt = 0.08`` s even a 10° error asks for 2.2 rad/s, beyond the P3-DX's 100 °/s, so the clamp is
    active most of the time. When ``rot_decel`` is given, ``|ω|`` is also capped at
    ``sqrt(2 · rot_decel · |err|)``: the robot can then brake its rotation at the wanted heading instead of
    overshooting it (its angular acceleration is limited).
    """
    limit: FloatArray | float = w_max
    if rot_decel is not None:
        limit = np.minimum(w_max, np.sqrt(2.0 * rot_decel * np.abs(err)))
    out: FloatArray = np.maximum(np.minimum(err / dt, limit), np.negative(limit))
    return out


def linear_velocity(v_max: float, max_rep: FloatArray, k_f: FloatArray) -> FloatArray:
    """Eq. 7: ``v = v_max / (1 + max_j |F_rep,j| / k_f)``; ``v_max`` with no repulsion, ``v_max/2`` at ``D_min``."""
    out: FloatArray = v_max / (1.0 + np.asarray(max_rep) / np.asarray(k_f))
    return out


def heading_slowdown(v: FloatArray, err: FloatArray) -> FloatArray:
    """Not in the paper: ``v · max(cos(err), 0)``, so the robot turns (nearly) in place towards a force
    behind it instead of driving a full-speed loop while eq. 6 turns it round."""
    out: FloatArray = v * np.maximum(np.cos(err), 0.0)
    return out


@dataclass(frozen=True, slots=True)
class ObstacleGeometry:
    """Per-cycle, parameter-independent geometry of the obstacle points relative to the robot.

    ``units`` (M, 2) eq. 10 directions; ``centre`` (M,) centre distances; ``d_j`` (M,) edge distances;
    ``cos_theta`` (M,) cosine of eq. 15's bearing θ = θ_0 − θ_t.
    """

    units: FloatArray
    centre: FloatArray
    d_j: FloatArray
    cos_theta: FloatArray

    @property
    def count(self) -> int:
        return int(self.d_j.shape[0])


def obstacle_geometry(x: float, y: float, theta_t: float, points: FloatArray, r_r: float) -> ObstacleGeometry:
    """Precompute eqs. 10 and 15 and ``D_j`` for the points ``A_j`` (M, 2) seen from pose (x, y, θ_t).

    ``cos θ = cos(θ_0 − θ_t) = (A_j − p)·h / |A_j − p|`` with ``h`` the heading unit vector, so no arctan is
    needed; since eq. 10's ``u_j`` points from ``A_j`` to the robot, ``cos θ = −u_j · h``.
    """
    units, centre = repulsive_directions(x, y, points)
    cos_theta = -(units[:, 0] * math.cos(theta_t) + units[:, 1] * math.sin(theta_t))
    return ObstacleGeometry(units=units, centre=centre, d_j=edge_distance(centre, r_r), cos_theta=cos_theta)


@dataclass(frozen=True, slots=True)
class FieldSettings:
    """The constants of the field that the PSO does not tune (paper §IV and the robot's limits). No defaults:
    ``PlannerConfig.field_settings`` builds them from the planner's settings, which hold each default once."""

    v_max: float  # m/s, paper §IV
    f_max: float  # F_max, paper §IV
    r_r: float  # m, R_r (the robot's radius)
    dt: float  # s, Δt of eqs. 4 and 6
    w_max: float  # rad/s, the robot's rotational limit
    v_floor: float  # m/s, the floor of v_r in eq. 14
    d_max_floor: float  # m, the floor of D_max (eq. 13) straight ahead
    d_max_floor_side: float  # m, the floor beside and behind (direction_floor)
    e_r_max: float  # clip of E_r (eq. 14) below 1
    rot_decel: float | None  # rad/s², braking-aware ω cap; None: plain clamp
    heading_slowdown: bool  # v · max(cos(heading error), 0) after eq. 7

    def __post_init__(self) -> None:
        if not (self.v_max > 0 and self.f_max > 0 and self.r_r > 0 and self.dt > 0 and self.w_max > 0):
            raise ValueError("v_max, f_max, r_r, dt and w_max must be positive")
        if not 0.0 < self.e_r_max < 1.0:
            raise ValueError("e_r_max must lie in (0, 1) so that eq. 13 stays finite")
        if self.d_max_floor < 0.0 or self.d_max_floor_side < 0.0:
            raise ValueError("d_max_floor and d_max_floor_side must be non-negative")
        if self.v_floor < 0.0:
            raise ValueError("v_floor must be >= 0 (0: the paper's eq. 14, a stopped robot feels no field)")
        if self.rot_decel is not None and self.rot_decel <= 0.0:
            raise ValueError("rot_decel must be positive or None")


def field_force(
    params: FloatArray,
    x: float,
    y: float,
    v_r: float,
    goal: tuple[float, float],
    geometry: ObstacleGeometry,
    settings: FieldSettings,
    escape_side: float | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Eqs. 5 and 8-15 for P parameter vectors: ``(F_total (P, 2), max_j |F_rep,j| (P,), escape side (P,))``.

    ``escape_side``: ``None`` for the paper's field alone; a number enables ``escape_force`` (0: choose the
    side, ±1: the latched side).
    """
    s = settings
    k_r, k_v, k_f = params[:, K_R], params[:, K_V], params[:, K_F]
    q, k_dmin = params[:, Q], params[:, K_DMIN]
    f_att = attractive_force(q, x, y, goal[0], goal[1])
    n = params.shape[0]
    if geometry.count == 0:
        return f_att, np.zeros(n), np.zeros(n)
    er = e_r(v_r, s.v_max, k_v, s.v_floor, s.e_r_max)
    dmax = d_max(k_r, er, s.r_r, geometry.cos_theta, s.d_max_floor, s.d_max_floor_side)
    mag = repulsive_magnitude(geometry.d_j, dmax, d_min(k_dmin, dmax), k_f, s.f_max)
    max_rep: FloatArray = mag.max(axis=1)
    if escape_side is None:
        return total_force(f_att, mag, geometry.units), max_rep, np.zeros(n)
    f_tot, sides = escape_force(f_att, mag @ geometry.units, escape_side)
    return f_tot, max_rep, sides


def field_control(
    params: FloatArray,
    x: float,
    y: float,
    theta_t: float,
    v_r: float,
    goal: tuple[float, float],
    geometry: ObstacleGeometry,
    settings: FieldSettings,
    escape_side: float | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Eqs. 5-15 for P parameter vectors X = [k_r, k_v, k_f, Q, k_dmin] (``params`` (P, 5)).

    ``escape_side`` as in ``field_force``. Returns ``(v, ω, max_j |F_rep,j|, escape side used)``, each ``(P,)``.
    """
    s = settings
    f_tot, max_rep, sides = field_force(params, x, y, v_r, goal, geometry, settings, escape_side)
    err = heading_error(f_tot, theta_t)
    w = angular_velocity(err, s.dt, s.w_max, s.rot_decel)
    v = linear_velocity(s.v_max, max_rep, params[:, K_F])
    if s.heading_slowdown:
        v = heading_slowdown(v, err)
    return v, w, max_rep, sides
