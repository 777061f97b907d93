"""The DC-F² planner and its DVSF² baseline as plain objects: state in, (v, ω) and diagnostics out.

No networking and no clock: the control loop calls ``step`` every 40 ms with the robot's odometry pose
(x, y, θ_t), its measured speed v_r and the obstacle points (sonar endpoints in the odometry frame, e.g.
from ``ObstacleMemory``), and sends the returned (v, ω). SI units (m, rad, m/s, rad/s).

- ``Dcf2Planner``: the paper's DC-F² — every cycle a PSO (``controller.pso``) picks
  X = [k_r, k_v, k_f, Q, k_dmin] (eq. 19) by the fitness of eq. 18 and the best particle's control of the
  field (eqs. 5-15) is commanded.
- ``Dvsf2Planner``: the same field with the fixed parameters ``PlannerConfig.fixed_params`` and no PSO.

Both apply the same decisions where the paper is silent (docs/planner.md): the field floor and E_r clip
(controller.field), the braking-aware ω clamp, a goal approach that lets the robot stop inside the
tolerance, and a safety cap on v so the robot can always stop, at its deceleration limit, short of every
obstacle point in a corridor ahead of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controller.field import FieldSettings
from controller.pso import DEFAULT_BOUNDS, CycleFitness, ParticleSwarm, PsoBounds, PsoSettings

__all__ = [
    "Dcf2Planner",
    "Dvsf2Planner",
    "ObstacleMemory",
    "PlannerConfig",
    "PlannerOutput",
    "safe_speed",
    "stopping_speed",
]

FloatArray = NDArray[np.float64]
Params = tuple[float, float, float, float, float]


@dataclass(frozen=True, slots=True)
class PlannerConfig:
    """Every setting of the planners in one place (defaults: paper §IV and the MobileSim p3dx model)."""

    v_max: float = 0.4  # m/s, paper §IV
    f_max: float = 30.0  # F_max, paper §IV
    dt: float = 0.08  # s, Δt of eqs. 4 and 6, paper §III-C
    cycle: float = 0.04  # s, the control period (paper §IV)
    phi1: float = 0.3  # eq. 18, paper §III-C
    phi2: float = 0.7
    robot_radius: float = 0.25  # m, R_r (ARIA P3-DX radius)
    w_max: float = math.radians(100.0)  # rad/s, MobileSim p3dx rotational limit: eq. 6 is clamped to it
    rot_decel: float | None = math.radians(100.0)  # rad/s², braking-aware cap on ω (None: plain clamp)
    trans_decel: float = 0.3  # m/s², the robot's deceleration, used by the safety cap and the goal approach
    goal_tolerance: float = 0.10  # m
    v_floor: float = 0.1  # m/s, floor of v_r in eq. 14 (a stopped robot still has a field)
    d_max_floor: float = 0.25  # m, floor of D_max in eq. 13 (reaches past the safety stop distance)
    e_r_max: float = 0.95  # E_r is clipped below 1 (eq. 13 finite and positive)
    pso: PsoSettings = field(default_factory=PsoSettings)
    bounds: PsoBounds = DEFAULT_BOUNDS
    horizon_steps: int = 20  # eq. 4 applied this many times in the fitness (1: the paper's single step)
    fixed_params: Params = (3.0, 1.5, 10.0, 5.0, 0.3)  # k_r, k_v, k_f, Q, k_dmin: DVSF² and first warm start
    memory_s: float = 0.6  # s, obstacle memory length (ObstacleMemory)
    memory_thin: float = 0.03  # m, a new point this close to a remembered one replaces it
    memory_capacity: int = 512
    safety: bool = True  # the stopping-distance cap on v
    stop_margin: float = 0.05  # m, the robot plans to stop this far short of contact
    corridor_margin: float = 0.03  # m, extra half-width of the corridor swept ahead
    reaction_time: float = 0.1  # s, command latency (one cycle) plus the age of a sonar reading
    goal_approach: bool = True  # cap v so the robot can stop inside the goal tolerance
    escape: bool = True  # local-minimum escape along the obstacle (controller.field.escape_force)
    escape_release: float = 2.0  # s without escape before the latched side is released

    def __post_init__(self) -> None:
        positive = {
            "v_max": self.v_max, "f_max": self.f_max, "dt": self.dt, "cycle": self.cycle,
            "robot_radius": self.robot_radius, "w_max": self.w_max, "trans_decel": self.trans_decel,
            "goal_tolerance": self.goal_tolerance, "memory_s": self.memory_s,
        }
        for name, value in positive.items():
            if not value > 0.0:
                raise ValueError(f"{name} must be positive, got {value}")
        if self.phi1 < 0.0 or self.phi2 < 0.0 or not math.isclose(self.phi1 + self.phi2, 1.0):
            raise ValueError("phi1 and phi2 must be non-negative and sum to 1 (eq. 18)")
        if self.stop_margin < 0.0 or self.corridor_margin < 0.0 or self.reaction_time < 0.0:
            raise ValueError("safety margins and reaction time must be non-negative")
        if self.memory_thin < 0.0 or self.memory_capacity < 16:
            raise ValueError("memory_thin must be >= 0 and memory_capacity >= 16")
        if not self.bounds.contains(np.array(self.fixed_params)):
            raise ValueError("fixed_params must lie inside the PSO bounds (they seed the first warm start)")
        self.field_settings()  # validates v_floor, e_r_max, rot_decel

    def field_settings(self) -> FieldSettings:
        return FieldSettings(
            v_max=self.v_max, f_max=self.f_max, r_r=self.robot_radius, dt=self.dt, w_max=self.w_max,
            v_floor=self.v_floor, d_max_floor=self.d_max_floor, e_r_max=self.e_r_max, rot_decel=self.rot_decel,
        )


@dataclass(frozen=True, slots=True)
class PlannerOutput:
    """One cycle's command and diagnostics.

    ``v``, ``w``: the command (m/s, rad/s). ``v_field``, ``w_field``: the field's control before the safety
    cap and goal approach. ``params``: the X used (eq. 19). ``fitness``: its eq. 18 value (nan once reached).
    ``nearest``: the smallest edge distance D_j (m, inf with no points). ``goal_distance``: centre to goal.
    ``limited``: the safety cap or goal approach lowered v. ``evaluations``: fitness evaluations this cycle.
    """

    v: float
    w: float
    reached: bool
    params: Params
    fitness: float
    nearest: float
    n_points: int
    goal_distance: float
    v_field: float
    w_field: float
    limited: bool
    evaluations: int


class ObstacleMemory:
    """Recent sonar endpoints in the odometry frame, with timestamps.

    The caller adds only real hits (a reading at the sonar's maximum range is no obstacle). A point is kept
    for ``horizon`` seconds (default 0.6 s: a real Pioneer fires each transducer once every 8 × 40 ms =
    0.32 s, so the memory holds about two sweeps of the ring, while a mover at 0.5 m/s leaves a trail of at
    most 0.3 m). A new point closer than ``thin`` to a remembered point replaces it (position and time):
    repeated echoes off the same spot are not summed again and again in eq. 5, and a sliding echo off a
    moving obstacle is updated instead of smeared. At most ``capacity`` points; the oldest slot is reused.
    """

    __slots__ = ("_count", "_next", "_t", "_xy", "capacity", "horizon", "thin")

    def __init__(self, horizon: float = 0.6, thin: float = 0.03, capacity: int = 512) -> None:
        if horizon <= 0.0 or thin < 0.0 or capacity < 1:
            raise ValueError("horizon must be positive, thin non-negative, capacity at least 1")
        self.horizon = horizon
        self.thin = thin
        self.capacity = capacity
        self._xy = np.zeros((capacity, 2))
        self._t = np.full(capacity, -np.inf)
        self._next = 0
        self._count = 0

    @classmethod
    def from_config(cls, config: PlannerConfig) -> ObstacleMemory:
        return cls(config.memory_s, config.memory_thin, config.memory_capacity)

    def clear(self) -> None:
        self._t.fill(-np.inf)
        self._next = 0
        self._count = 0

    def add(self, t: float, points: FloatArray) -> None:
        """Remember the hits ``points`` (K, 2) seen at time ``t`` (s)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if pts.shape[0] == 0:
            return
        if self.thin > 0.0 and self._count:
            live = self._t >= t - self.horizon
            d2 = (pts[:, None, 0] - self._xy[:, 0]) ** 2 + (pts[:, None, 1] - self._xy[:, 1]) ** 2
            d2[:, ~live] = np.inf
            j = np.argmin(d2, axis=1)
            close = d2[np.arange(pts.shape[0]), j] < self.thin * self.thin
            if close.any():
                self._xy[j[close]] = pts[close]
                self._t[j[close]] = t
                pts = pts[~close]
        k = pts.shape[0]
        if k == 0:
            return
        if k > self.capacity:
            pts = pts[-self.capacity :]
            k = self.capacity
        slots = (self._next + np.arange(k)) % self.capacity
        self._xy[slots] = pts
        self._t[slots] = t
        self._next = int((self._next + k) % self.capacity)
        self._count = min(self._count + k, self.capacity)

    def points(self, t: float) -> FloatArray:
        """The points seen within the last ``horizon`` seconds before ``t``: (M, 2)."""
        keep = (self._t >= t - self.horizon) & (self._t <= t)
        out: FloatArray = self._xy[keep]
        return out

    def __len__(self) -> int:
        return int(np.count_nonzero(np.isfinite(self._t)))


def stopping_speed(gap: float, decel: float, reaction_time: float) -> float:
    """The largest v with ``v · t_r + v² / (2 a) ≤ gap``: ``a (−t_r + sqrt(t_r² + 2 gap / a))``, 0 if gap ≤ 0."""
    if gap <= 0.0:
        return 0.0
    return decel * (-reaction_time + math.sqrt(reaction_time * reaction_time + 2.0 * gap / decel))


def corridor_gap(
    x: float, y: float, theta: float, points: FloatArray, radius: float, half_width: float
) -> float:
    """Free travel straight ahead before the disc of ``radius`` touches a point of the corridor ahead.

    Points are taken in the robot frame (forward ``f``, left ``l``); those with ``f > 0`` and
    ``|l| < half_width`` block, at a travel ``f − sqrt(half_width² − l²)`` (the contact distance of a disc of
    radius ``half_width``). Returns ``inf`` when nothing is in the corridor; negative when one is inside.
    """
    del radius  # the corridor's half-width already includes the robot radius
    if points.shape[0] == 0:
        return math.inf
    c, s = math.cos(theta), math.sin(theta)
    dx, dy = points[:, 0] - x, points[:, 1] - y
    fwd = c * dx + s * dy
    lat = -s * dx + c * dy
    inside = (fwd > 0.0) & (np.abs(lat) < half_width)
    if not inside.any():
        return math.inf
    travel = fwd[inside] - np.sqrt(half_width * half_width - lat[inside] ** 2)
    return float(travel.min())


def safe_speed(v: float, x: float, y: float, theta: float, points: FloatArray, config: PlannerConfig) -> float:
    """The safety guarantee: cap ``v`` so the robot can stop before any obstacle point ahead.

    The corridor is the band swept by the robot's disc inflated by ``corridor_margin``; the robot must be
    able to stop, after ``reaction_time`` at its current command and then at ``trans_decel``, at least
    ``stop_margin`` short of the first point in it. A point already within the inflated disc and ahead
    (forward component > 0) gives v = 0: the robot never drives towards a point that close; it may still turn.
    """
    half = config.robot_radius + config.corridor_margin
    gap = corridor_gap(x, y, theta, points, config.robot_radius, half) - config.stop_margin
    if math.isinf(gap):
        return v
    return min(v, stopping_speed(gap, config.trans_decel, config.reaction_time))


class _FieldPlanner:
    """Shared step of both planners; subclasses choose the parameters X of a cycle."""

    def __init__(self, goal: tuple[float, float], config: PlannerConfig | None = None) -> None:
        self.config = config if config is not None else PlannerConfig()
        self._settings = self.config.field_settings()
        self.goal = (float(goal[0]), float(goal[1]))
        self._side = 0.0
        self._idle = 0

    @property
    def escape_side(self) -> float:
        """The latched local-minimum escape side: +1 left of the obstacle, −1 right, 0 none."""
        return self._side

    def set_goal(self, goal: tuple[float, float]) -> None:
        self.goal = (float(goal[0]), float(goal[1]))
        self._side = 0.0
        self._idle = 0

    def _choose(self, fit: CycleFitness) -> tuple[FloatArray, float, int]:
        raise NotImplementedError

    def _latch(self, side: float) -> None:
        """Keep the escape side while escaping; release it after ``escape_release`` s without escape."""
        if side != 0.0:
            self._side = side
            self._idle = 0
        elif self._side != 0.0:
            self._idle += 1
            if self._idle * self.config.cycle >= self.config.escape_release:
                self._side = 0.0
                self._idle = 0

    def _current_params(self) -> Params:
        raise NotImplementedError

    def step(self, x: float, y: float, theta: float, v_measured: float, obstacles: FloatArray) -> PlannerOutput:
        """One control cycle: pose and measured speed from odometry, obstacle points (M, 2), odometry frame."""
        cfg = self.config
        pts = np.asarray(obstacles, dtype=np.float64).reshape(-1, 2)
        d_goal = math.hypot(self.goal[0] - x, self.goal[1] - y)
        if d_goal <= cfg.goal_tolerance:
            nearest = (
                float(np.hypot(pts[:, 0] - x, pts[:, 1] - y).min()) - cfg.robot_radius if len(pts) else math.inf
            )
            return PlannerOutput(
                v=0.0, w=0.0, reached=True, params=self._current_params(), fitness=math.nan, nearest=nearest,
                n_points=int(pts.shape[0]), goal_distance=d_goal, v_field=0.0, w_field=0.0, limited=False,
                evaluations=0,
            )
        fit = CycleFitness(
            x, y, theta, v_measured, self.goal, pts, self._settings,
            phi1=cfg.phi1, phi2=cfg.phi2, m_nearest=cfg.pso.m_nearest, horizon_steps=cfg.horizon_steps,
            escape_side=self._side if cfg.escape else None,
        )
        params, fitness_value, evaluations = self._choose(fit)
        v_arr, w_arr, _, side_arr = fit.controls(params[None, :])
        v_field, w_field = float(v_arr[0]), float(w_arr[0])
        self._latch(float(side_arr[0]))
        v = v_field
        if cfg.goal_approach:
            v = min(v, stopping_speed(d_goal - 0.5 * cfg.goal_tolerance, cfg.trans_decel, cfg.reaction_time))
        if cfg.safety:
            v = safe_speed(v, x, y, theta, pts, cfg)
        p = params.tolist()
        return PlannerOutput(
            v=v, w=w_field, reached=False, params=(p[0], p[1], p[2], p[3], p[4]), fitness=fitness_value,
            nearest=fit.nearest_edge_distance, n_points=int(pts.shape[0]), goal_distance=d_goal,
            v_field=v_field, w_field=w_field, limited=v < v_field, evaluations=evaluations,
        )


class Dcf2Planner(_FieldPlanner):
    """DC-F²: a PSO over X every cycle, warm-started from the previous cycle's best (first: fixed_params)."""

    def __init__(
        self, goal: tuple[float, float], config: PlannerConfig | None = None, rng: np.random.Generator | None = None
    ) -> None:
        super().__init__(goal, config)
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._swarm = ParticleSwarm(self.config.bounds, self.config.pso, self._rng)
        self._warm: FloatArray = np.array(self.config.fixed_params, dtype=np.float64)

    def _current_params(self) -> Params:
        p = self._warm.tolist()
        return (p[0], p[1], p[2], p[3], p[4])

    def _choose(self, fit: CycleFitness) -> tuple[FloatArray, float, int]:
        result = self._swarm.optimize(fit, self._warm)
        self._warm = result.best
        return result.best, result.fitness, result.evaluations


class Dvsf2Planner(_FieldPlanner):
    """DVSF²: the same field with the fixed parameters ``config.fixed_params`` and no PSO (the baseline)."""

    def __init__(
        self, goal: tuple[float, float], config: PlannerConfig | None = None, rng: np.random.Generator | None = None
    ) -> None:
        super().__init__(goal, config)
        del rng  # same interface as Dcf2Planner; the baseline draws no random numbers
        self._params = np.array(self.config.fixed_params, dtype=np.float64)

    def _current_params(self) -> Params:
        return self.config.fixed_params

    def _choose(self, fit: CycleFitness) -> tuple[FloatArray, float, int]:
        return self._params, float(fit(self._params[None, :])[0]), 1
