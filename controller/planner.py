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

from controller.avoid import AvoidSettings, check_command, radial_at_least, with_reversals
from controller.field import FieldSettings, angular_velocity, wrap_angle
from controller.pso import DEFAULT_BOUNDS, CycleFitness, ParticleSwarm, PsoBounds, PsoSettings

__all__ = [
    "Dcf2Planner",
    "Dvsf2Planner",
    "ObstacleMemory",
    "PlannerConfig",
    "PlannerOutput",
    "arc_gap",
    "evasive_command",
    "predict_points",
    "safe_speed",
    "stopping_speed",
    "sweep_points",
]

FloatArray = NDArray[np.float64]
Params = tuple[float, float, float, float, float]

GRID_CELL = 0.05  # m, the free-space grid's cell (ObstacleMemory)
GRID_HALF = 15.0  # m, the grid covers ±GRID_HALF of the odometry origin
MOVING_LINK = 0.3  # m, a moving hit this close to one of an earlier scan is the same object (ObstacleMemory)
MOVING_CHAIN_S = 0.5  # s, ... when that one is at most this old
TRACK_RADIUS = 0.5  # m, a moving hit's velocity is fitted to the moving hits this close ...
TRACK_WINDOW_S = 1.5  # s, ... of the last this many seconds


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
    d_max_floor: float = 0.25  # m, floor of D_max in eq. 13 ahead (reaches past the safety stop distance)
    d_max_floor_side: float = 0.45  # m, floor of D_max beside and behind (field.direction_floor)
    e_r_max: float = 0.95  # E_r is clipped below 1 (eq. 13 finite and positive)
    pso: PsoSettings = field(default_factory=PsoSettings)
    bounds: PsoBounds = DEFAULT_BOUNDS
    horizon_steps: int = 20  # eq. 4 applied this many times in the fitness (1: the paper's single step)
    fixed_params: Params = (3.0, 1.5, 10.0, 5.0, 0.3)  # k_r, k_v, k_f, Q, k_dmin: DVSF² and first warm start
    memory_s: float = 0.6  # s, obstacle memory length (ObstacleMemory)
    memory_thin: float = 0.03  # m, a new point this close to a remembered one replaces it
    memory_capacity: int = 512
    min_range_near: bool = True  # a reading at the sonar's minimum range is a hit at the robot's edge (loop)
    safety: bool = True  # the stopping-distance cap on v
    safety_rate: bool = True  # the cap moves approaching points by what they cover while the robot stops
    safety_sweep_s: float = 0.0  # s, > 0: the cap also sees each approaching point's path this far ahead (off)
    stop_margin: float = 0.05  # m, the robot plans to stop this far short of contact
    corridor_margin: float = 0.03  # m, extra half-width of the corridor swept ahead
    reaction_time: float = 0.1  # s, command latency (one cycle) plus the age of a sonar reading
    goal_approach: bool = True  # cap v so the robot can stop inside the goal tolerance
    escape: bool = True  # local-minimum escape along the obstacle (controller.field.escape_force)
    escape_release: float = 2.0  # s without escape before the latched side is released
    sweep: bool = True  # with velocities: approaching points repeated along their velocity (sweep_points)
    predict_s: float = 1.0  # s, an approaching point is moved this far ahead in time towards the robot
    approach_max: float = 0.6  # m/s, cap of a point's approach speed (sonar artefacts)
    evade: bool = True  # evasive move when an approaching point is inside the danger radius
    danger_radius: float = 0.35  # m, edge distance of a (predicted) approaching point that triggers evasion
    approach_min: float = 0.1  # m/s, slower approach counts as static (surface sampling of static objects)
    v_reverse: float = 0.25  # m/s, largest backwards speed (evasion only)
    evade_bearing: float = 0.0  # rad, if > 0 only a threat beyond ±evade_bearing of the heading is evaded
    evade_rate: float = 0.10  # m/s, only a point approaching at least this fast is evaded
    evade_yield: float = 0.05  # m/s, ... and faster than the robot itself closes on it, by this much
    evade_release: float = 0.10  # m, hysteresis: while evading, the danger radius grows by this much
    evade_hold: float = 0.6  # s, evasion (and its direction) is held this long after the last trigger
    evade_copies: bool = True  # the evasion also reacts to the swept copies (sweep_points), not only to hits
    evade_velocity: bool = False  # choose the evasion's direction from the threats' velocities (measured worse)
    evade_arc: bool = True  # the evasion's stopping-distance cap also follows the arc it turns on (arc_gap)
    free_space_s: float = 2.0  # s, ObstacleMemory: a hit in a cell a ray saw free this recently can be moving ...
    free_margin: float = 0.1  # m, ... (a ray's cells count free up to this short of its end)
    static_support: float = 0.05  # m, ... unless an earlier hit lies this close ...
    static_age: float = 0.5  # s, ... and is at least this old ...
    static_history: float = 2.0  # s, ... and at most this old
    moving_confirm_s: float = 0.3  # s, a moving hit counts once one of an earlier scan this recent confirms it
    static_support_moving: bool = True  # a moving hit supports a later one as static (False: only where one stayed)
    avoid: bool = False  # the mover check (controller.avoid) on the final command
    avoid_horizon: float = 2.0  # s, its rollout length
    avoid_margin: float = 0.15  # m, edge distance to a moving point it keeps
    avoid_rate_min: float = 0.2  # m/s, a point approaching faster comes at least that fast in the check (inf: off)
    avoid_reversal: bool = False  # the check also rolls each receding mover point out coming back (with_reversals)
    fitness_unit: float = 1.0  # m: eqs. 16-18 in metres (1) or in ARIA's millimetres (0.001)
    obstacle_separation: float = 0.0  # m, eq. 18's m nearest obstacles: points closer than this are one (0: points)
    heading_tau: float = 0.0  # s, low-pass time constant of the force direction before eq. 6 (0: the paper's)
    stall_s: float = 15.0  # s without stall_progress towards the goal that starts the recovery (0: off)
    stall_progress: float = 0.3  # m, progress towards the goal that counts (and ends a recovery)
    recovery_unit: float = 0.3  # fitness_unit during a recovery
    recovery_static: bool = True  # the recovery weighs only cycles in which nothing is seen moving

    def __post_init__(self) -> None:
        positive = {
            "v_max": self.v_max, "f_max": self.f_max, "dt": self.dt, "cycle": self.cycle,
            "robot_radius": self.robot_radius, "w_max": self.w_max, "trans_decel": self.trans_decel,
            "goal_tolerance": self.goal_tolerance, "memory_s": self.memory_s, "avoid_horizon": self.avoid_horizon,
            "avoid_margin": self.avoid_margin, "fitness_unit": self.fitness_unit,
            "stall_progress": self.stall_progress, "recovery_unit": self.recovery_unit,
        }
        for name, value in positive.items():
            if not value > 0.0:
                raise ValueError(f"{name} must be positive, got {value}")
        if self.phi1 < 0.0 or self.phi2 < 0.0 or not math.isclose(self.phi1 + self.phi2, 1.0):
            raise ValueError("phi1 and phi2 must be non-negative and sum to 1 (eq. 18)")
        if self.stop_margin < 0.0 or self.corridor_margin < 0.0 or self.reaction_time < 0.0:
            raise ValueError("safety margins and reaction time must be non-negative")
        if self.stall_s < 0.0:
            raise ValueError(f"stall_s must be >= 0 (0: no stall recovery), got {self.stall_s}")
        if self.safety_sweep_s < 0.0:
            raise ValueError(f"safety_sweep_s must be >= 0 (0: off), got {self.safety_sweep_s}")
        if self.memory_thin < 0.0 or self.memory_capacity < 16:
            raise ValueError("memory_thin must be >= 0 and memory_capacity >= 16")
        if not self.bounds.contains(np.array(self.fixed_params)):
            raise ValueError("fixed_params must lie inside the PSO bounds (they seed the first warm start)")
        self.field_settings()  # validates v_floor, e_r_max, rot_decel

    def field_settings(self) -> FieldSettings:
        return FieldSettings(
            v_max=self.v_max, f_max=self.f_max, r_r=self.robot_radius, dt=self.dt, w_max=self.w_max,
            v_floor=self.v_floor, d_max_floor=self.d_max_floor, d_max_floor_side=self.d_max_floor_side,
            e_r_max=self.e_r_max, rot_decel=self.rot_decel,
        )

    def avoid_settings(self) -> AvoidSettings:
        return AvoidSettings(
            horizon=self.avoid_horizon, margin=self.avoid_margin, v_max=self.v_max, v_reverse=self.v_reverse,
            w_max=self.w_max, accel=self.trans_decel,
            rot_accel=self.rot_decel if self.rot_decel is not None else self.w_max / self.cycle,
            radius=self.robot_radius,
        )


@dataclass(frozen=True, slots=True)
class PlannerOutput:
    """One cycle's command and diagnostics.

    ``v``, ``w``: the command (m/s, rad/s). ``v_field``, ``w_field``: the field's control before the safety
    cap and goal approach. ``params``: the X used (eq. 19). ``fitness``: its eq. 18 value (nan once reached).
    ``nearest``: the smallest edge distance D_j (m, inf with no points). ``goal_distance``: centre to goal.
    ``limited``: the safety cap or goal approach lowered v. ``evaluations``: fitness evaluations this cycle.
    ``evading``: the evasive move or the mover check (``PlannerConfig.avoid``) replaced the field's command.
    ``recovering``: the stall recovery (``PlannerConfig.stall_s``) weighed this cycle's fitness.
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
    evading: bool = False
    recovering: bool = False


class ObstacleMemory:
    """Recent sonar endpoints in the odometry frame, with timestamps, and which of them are on something moving.

    The caller adds only real hits (a reading at the sonar's maximum range is no obstacle). A point is kept
    for ``horizon`` seconds (default 0.6 s: a real Pioneer fires each transducer once every 8 × 40 ms =
    0.32 s, so the memory holds about two sweeps of the ring, while a mover at 0.5 m/s leaves a trail of at
    most 0.3 m). A new point closer than ``thin`` to a remembered point replaces it (position and time):
    repeated echoes off the same spot are not summed again and again in eq. 5, and a sliding echo off a
    moving obstacle is updated instead of smeared. At most ``capacity`` points; the oldest slot is reused.

    Not in the paper (docs/planner.md, "moving hits"): with rays (``add_rays``) every hit is classified when it
    is added, as *moving* or static. Odometry is exact over seconds and a static surface stays where it is in
    the odometry frame, so a static hit has *support*: an earlier hit within ``support`` m, between
    ``support_age`` and ``support_history`` s old (a mover at 0.3 m/s has moved 15 cm in 0.5 s). A hit without
    support is moving when a ray saw its place free (a 5 cm cell crossed, more than ``free_margin`` before
    the ray's end, between 0.1 and ``free_s`` s ago) or when it lies within ``MOVING_LINK`` m of a moving hit
    of the last ``MOVING_CHAIN_S`` s (the same object, scan after scan). It counts (``points_and_motion``) once
    confirmed: a moving hit of an earlier scan, at most ``confirm_s`` s older, lies within ``MOVING_LINK`` m
    (0: at once). A static surface seen past by a grazing ray looks moving once here and there, a mover scan
    after scan.

    With ``support_moving`` False a *moving* hit supports a later one only where something stayed: when a hit
    between ``support_age / 2`` and ``support_age`` old lies within ``support`` m as well. A mover that turns
    back over its own earlier hits (a shuttle at the end of its track) stays moving; one that stops (a robot
    parked at its goal) turns static once it has stayed ``support_age`` s (docs/planner.md, "13 December,
    night").
    """

    __slots__ = (
        "_count", "_fit", "_free_t", "_has_rays", "_hist_moving", "_hist_t", "_hist_xy", "_moving", "_next",
        "_scans", "_t", "_xy", "capacity", "confirm_s", "free_margin", "free_s", "horizon", "support",
        "support_age", "support_history", "support_moving", "thin",
    )

    def __init__(self, horizon: float = 0.6, thin: float = 0.03, capacity: int = 512, *, free_s: float = 2.0,
                 free_margin: float = 0.1, support: float = 0.05, support_age: float = 0.5,
                 support_history: float = 2.0, confirm_s: float = 0.3, support_moving: bool = True) -> None:
        if horizon <= 0.0 or thin < 0.0 or capacity < 1:
            raise ValueError("horizon must be positive, thin non-negative, capacity at least 1")
        if free_s <= 0.1 or free_margin < 0.0 or support < 0.0 or confirm_s < 0.0:
            raise ValueError("free_s must exceed 0.1 s; free_margin, support and confirm_s must be non-negative")
        if not 0.0 < support_age < support_history:
            raise ValueError("support_age must be positive and below support_history")
        self.horizon = horizon
        self.thin = thin
        self.capacity = capacity
        self.free_s = free_s
        self.free_margin = free_margin
        self.support = support
        self.support_age = support_age
        self.support_history = support_history
        self.confirm_s = confirm_s
        self.support_moving = support_moving
        n = 2 * int(GRID_HALF / GRID_CELL)
        self._free_t = np.full((n, n), -np.inf)  # per 5 cm cell within ±GRID_HALF m: last time a ray crossed it
        self._moving = np.zeros(capacity, dtype=bool)  # per slot: the point is a (confirmed) moving hit
        self._xy = np.zeros((capacity, 2))
        self._t = np.full(capacity, -np.inf)
        self._next = 0
        self._count = 0
        self._has_rays = False
        self._hist_t = np.zeros(0)  # every hit of the last support_history s: time, position, moving (raw)
        self._hist_xy = np.zeros((0, 2))
        self._hist_moving = np.zeros(0, dtype=bool)
        self._scans = 0  # scans classified so far: the hit history's version
        # the last velocity fit (``_track_velocity``): (history version, scan time, points) -> (velocities, fitted)
        self._fit: tuple[tuple[int, float, bytes], FloatArray, NDArray[np.bool_]] | None = None

    @classmethod
    def from_config(cls, config: PlannerConfig) -> ObstacleMemory:
        return cls(config.memory_s, config.memory_thin, config.memory_capacity, free_s=config.free_space_s,
                   free_margin=config.free_margin, support=config.static_support, support_age=config.static_age,
                   support_history=config.static_history, confirm_s=config.moving_confirm_s,
                   support_moving=config.static_support_moving)

    def clear(self) -> None:
        self._t.fill(-np.inf)
        self._next = 0
        self._count = 0
        self._has_rays = False
        self._scans += 1
        self._fit = None
        self._free_t.fill(-np.inf)
        self._moving.fill(False)
        self._hist_t = np.zeros(0)
        self._hist_xy = np.zeros((0, 2))
        self._hist_moving = np.zeros(0, dtype=bool)

    def add_rays(self, t: float, origins: FloatArray, ends: FloatArray, *, width: float = 0.04,
                 margin: float = 0.08) -> None:
        """Remember the free space of one scan: each reading's ray from its transducer ``origins`` (K, 2) to its
        endpoint ``ends`` (K, 2) (the echo, or the point at maximum range when nothing was seen).

        Not in the paper (docs/planner.md, "free space"). A remembered point that one of these rays passes
        through (within ``width`` of the ray, more than ``margin`` before its end) is no longer there: it is
        forgotten at once instead of after ``horizon`` s, so a mover leaves no trail of stale points. The cells
        the rays cross are marked free for the moving-hit test.
        """
        o = np.asarray(origins, dtype=np.float64).reshape(-1, 2)
        e = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
        if o.shape[0] == 0:
            return
        self._has_rays = True
        self._mark_free(t, o, e)
        live = np.flatnonzero((self._t >= t - self.horizon) & (self._t < t))
        if live.size:
            crossed = _through(self._xy[live], o, e, width, margin)
            self._t[live[crossed]] = -np.inf

    def add(self, t: float, points: FloatArray) -> None:
        """Remember the hits ``points`` (K, 2) seen at time ``t`` (s)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if pts.shape[0] == 0:
            return
        flags = self._classify(t, pts)
        if self.thin > 0.0 and self._count:
            live = self._t >= t - self.horizon
            d2 = (pts[:, None, 0] - self._xy[:, 0]) ** 2 + (pts[:, None, 1] - self._xy[:, 1]) ** 2
            d2[:, ~live] = np.inf
            j = np.argmin(d2, axis=1)
            close = d2[np.arange(pts.shape[0]), j] < self.thin * self.thin
            if close.any():
                self._xy[j[close]] = pts[close]
                self._t[j[close]] = t
                self._moving[j[close]] = flags[close]
                pts = pts[~close]
                flags = flags[~close]
        k = pts.shape[0]
        if k == 0:
            return
        if k > self.capacity:
            pts = pts[-self.capacity :]
            flags = flags[-self.capacity :]
            k = self.capacity
        slots = (self._next + np.arange(k)) % self.capacity
        self._xy[slots] = pts
        self._t[slots] = t
        self._moving[slots] = flags
        self._next = int((self._next + k) % self.capacity)
        self._count = min(self._count + k, self.capacity)

    def _classify(self, t: float, pts: FloatArray) -> NDArray[np.bool_]:
        """Which hits of a scan at ``t`` are moving (and confirmed); the scan joins the hit history."""
        n = pts.shape[0]
        recent = self._hist_t >= t - self.support_history
        self._hist_t, self._hist_xy = self._hist_t[recent], self._hist_xy[recent]
        self._hist_moving = self._hist_moving[recent]
        age = t - self._hist_t
        d2 = (pts[:, None, 0] - self._hist_xy[:, 0]) ** 2 + (pts[:, None, 1] - self._hist_xy[:, 1]) ** 2
        close = d2 < self.support * self.support
        support = close & (age >= self.support_age)
        if not self.support_moving:  # a moving hit supports only where something stayed (a younger hit there too)
            young = (age >= 0.5 * self.support_age) & (age < self.support_age)
            stayed = np.any(close & young, axis=1, keepdims=True)
            support &= ~self._hist_moving | stayed
        supported = support.any(axis=1)
        i, j, inside = self._cells(pts)
        free = self._free_t[i, j]
        seen_free = inside & (free >= t - self.free_s) & (free <= t - 0.1)
        linked = (d2 < MOVING_LINK * MOVING_LINK) & self._hist_moving & (age > 0.0)
        moving: NDArray[np.bool_] = ~supported & (seen_free | (linked & (age <= MOVING_CHAIN_S)).any(axis=1))
        counted = moving & (linked & (age <= self.confirm_s)).any(axis=1) if self.confirm_s > 0.0 else moving
        self._hist_t = np.concatenate((self._hist_t, np.full(n, t)))
        self._hist_xy = np.concatenate((self._hist_xy, pts))
        self._hist_moving = np.concatenate((self._hist_moving, moving))
        self._scans += 1
        return counted if self._has_rays else np.zeros(n, dtype=bool)

    def _cells(self, pts: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
        n = self._free_t.shape[0]
        ij = np.floor((pts + GRID_HALF) / GRID_CELL).astype(np.intp)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < n) & (ij[:, 1] >= 0) & (ij[:, 1] < n)
        return np.where(ok, ij[:, 0], 0), np.where(ok, ij[:, 1], 0), ok

    def _mark_free(self, t: float, origins: FloatArray, ends: FloatArray) -> None:
        """Mark the cells along each ray, up to ``free_margin`` before its end, free at ``t``."""
        u = ends - origins
        full = np.hypot(u[:, 0], u[:, 1])
        free = full - self.free_margin
        steps = np.arange(0.0, float(max(free.max(), 0.0)) + 1e-9, 0.5 * GRID_CELL)
        frac = steps[None, :] / np.maximum(full, 1e-9)[:, None]
        inside = steps[None, :] < free[:, None]
        pts = (origins[:, None, :] + frac[:, :, None] * u[:, None, :])[inside]
        i, j, ok = self._cells(pts)
        self._free_t[i[ok], j[ok]] = t

    def points(self, t: float) -> FloatArray:
        """The points seen within the last ``horizon`` seconds before ``t``: (M, 2)."""
        keep = (self._t >= t - self.horizon) & (self._t <= t)
        out: FloatArray = self._xy[keep]
        return out

    def points_and_approach(
        self, t: float, x: float, y: float, *, link: float = 0.4, min_age: float = 0.25, newest: float = 0.05,
        arrival: float = 0.15,
    ) -> tuple[FloatArray, FloatArray]:
        """``points_and_motion`` without the velocities."""
        pts, approach, _vel = self.points_and_motion(t, x, y, link=link, min_age=min_age, newest=newest,
                                                     arrival=arrival)
        return pts, approach

    def points_and_motion(
        self, t: float, x: float, y: float, *, link: float = 0.4, min_age: float = 0.25, newest: float = 0.05,
        arrival: float = 0.15,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The points of ``points(t)`` and, for each, how fast it approaches the robot at (x, y) (m/s, ≥ 0), and
        its velocity estimate (M, 2) (0 where the approach is 0).

        Not in the paper (docs/planner.md, "approaching points"). Distances are taken from the robot's
        *current* position, so a static point is as far in an old scan as in the newest one and the robot's own
        motion cancels out. For each point of the newest scan (within ``newest`` s of the latest time), the
        remembered points at least ``min_age`` s older and within ``link`` m of it (the same object, most
        likely) are found; if the nearest of them to the robot is farther than the new point, the object came
        nearer: approach = (d_old − d_new) / (age difference), and the velocity is the displacement from the
        nearest of them over its age. Older points and points with no such partner get 0.

        With rays (``add_rays``) only the newest scan's moving hits (the class docstring) count, and each
        approaches at least at ``arrival`` m/s (towards the robot when no older partner gives a velocity).
        """
        keep = (self._t >= t - self.horizon) & (self._t <= t)
        pts: FloatArray = self._xy[keep]
        ts = self._t[keep]
        approach = np.zeros(pts.shape[0])
        vel = np.zeros((pts.shape[0], 2))
        if pts.shape[0] == 0:
            return pts, approach, vel
        t_new = float(ts.max())
        newest_scan = ts >= t_new - newest
        new = np.flatnonzero(newest_scan & self._moving[keep]) if self._has_rays else np.flatnonzero(newest_scan)
        old = np.flatnonzero(ts <= t_new - min_age)
        if new.size == 0 or (old.size == 0 and not self._has_rays):
            return pts, approach, vel
        floor = arrival if self._has_rays else 0.0
        d = np.hypot(pts[:, 0] - x, pts[:, 1] - y)
        towards = np.stack((x - pts[new, 0], y - pts[new, 1]), axis=1) / np.maximum(d[new], 1e-6)[:, None]
        rate = np.full(new.size, floor)
        est = floor * towards
        if old.size:
            sep2 = (pts[new, None, 0] - pts[old, 0]) ** 2 + (pts[new, None, 1] - pts[old, 1]) ** 2
            partner = sep2 < link * link
            d_old = np.where(partner, d[old][None, :], np.inf)
            j = np.argmin(d_old, axis=1)
            best = d_old[np.arange(new.size), j]
            linked = np.isfinite(best)
            rate = np.where(linked, (best - d[new]) / np.maximum(t_new - ts[old][j], 1e-3), floor)
            near = np.argmin(np.where(partner, sep2, np.inf), axis=1)  # the old point nearest to each new
            disp = (pts[new] - pts[old][near]) / np.maximum(t_new - ts[old][near], 1e-3)[:, None]
            est = np.where(linked[:, None], disp, est)
        if self._has_rays:
            est = self._track_velocity(pts[new], t_new, est)
        approach[new] = np.maximum(rate, floor)
        vel[new] = np.where((approach[new] > 0.0)[:, None], est, 0.0)
        return pts, approach, vel

    def _track_velocity(self, pts: FloatArray, t_new: float, fallback: FloatArray) -> FloatArray:
        """The velocity of each moving hit ``pts`` (K, 2): the least-squares line through the moving hits of the
        last ``TRACK_WINDOW_S`` s within ``TRACK_RADIUS`` m of it, position against time (x and y apart), where
        at least 4 such hits span 0.2 s; ``fallback`` elsewhere. Hits off different parts of a mover's surface
        scatter about its path, and a fit over a second and a half of them finds its direction far better than
        the displacement from one older point (docs/planner.md, "moving hits"). The fit changes only with a new
        scan (every 100 ms), so the control cycles between two scans reuse it."""
        key = (self._scans, t_new, pts.tobytes())
        if self._fit is None or self._fit[0] != key:
            self._fit = (key, *self._fit_lines(pts, t_new))
        _key, vel, ok = self._fit
        return np.where(ok[:, None], vel, fallback)

    def _fit_lines(self, pts: FloatArray, t_new: float) -> tuple[FloatArray, NDArray[np.bool_]]:
        """``_track_velocity``'s fits (K, 2) and where there was one (K,)."""
        out = np.zeros((pts.shape[0], 2))
        age = t_new - self._hist_t
        near = (pts[:, None, 0] - self._hist_xy[:, 0]) ** 2 + (pts[:, None, 1] - self._hist_xy[:, 1]) ** 2
        sel = (near < TRACK_RADIUS * TRACK_RADIUS) & self._hist_moving & (age <= TRACK_WINDOW_S)
        n = sel.sum(axis=1)
        t_mean = (sel * self._hist_t).sum(axis=1) / np.maximum(n, 1)
        dt = np.where(sel, self._hist_t[None, :] - t_mean[:, None], 0.0)
        span = np.where(sel, self._hist_t, -np.inf).max(axis=1) - np.where(sel, self._hist_t, np.inf).min(axis=1)
        ok: NDArray[np.bool_] = (n >= 4) & (span >= 0.2)
        if ok.any():
            var = (dt[ok] * dt[ok]).sum(axis=1)
            out[ok] = (dt[ok] @ self._hist_xy) / var[:, None]  # Σ (t − t̄) p; Σ (t − t̄) = 0: the mean drops out
        return out, ok

    def __len__(self) -> int:
        return int(np.count_nonzero(np.isfinite(self._t)))


def _through(
    points: FloatArray, origins: FloatArray, ends: FloatArray, width: float, margin: float
) -> NDArray[np.bool_]:
    """For each point (N, 2): does a ray origin → end (R rays) pass within ``width`` of it, more than ``margin``
    before the ray's end (so the reading saw past the point)? ``(N,)``."""
    u = ends - origins
    length = np.hypot(u[:, 0], u[:, 1])
    ok = length > 1e-9
    ux = np.where(ok, u[:, 0] / np.where(ok, length, 1.0), 0.0)
    uy = np.where(ok, u[:, 1] / np.where(ok, length, 1.0), 0.0)
    rx = points[:, None, 0] - origins[:, 0]
    ry = points[:, None, 1] - origins[:, 1]
    along = rx * ux + ry * uy
    lateral = np.abs(rx * uy - ry * ux)
    hit = ok & (along > 0.0) & (along < length - margin) & (lateral < width)
    out: NDArray[np.bool_] = np.asarray(hit.any(axis=1), dtype=bool)
    return out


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


#: m, the arc corridor (``arc_gap``) is followed this far, in steps of ``ARC_STEP``.
ARC_REACH = 0.6
ARC_STEP = 0.02


def arc_gap(
    x: float, y: float, theta: float, curvature: float, points: FloatArray, half_width: float,
) -> float:
    """Free travel along the arc of ``curvature`` (rad/m, + to the left) from the pose before the disc of
    radius ``half_width`` about the centre touches a point; ``inf`` when it touches none within ``ARC_REACH``.

    Not in the paper. The arc is followed in steps of ``ARC_STEP``; the travel returned is the last step at
    which the disc was still clear of every point it comes nearer to (a point the disc already overlaps at
    the start but leaves does not block, as ``corridor_gap`` counts only points ahead).
    """
    if points.shape[0] == 0:
        return math.inf
    c, s = math.cos(theta), math.sin(theta)
    dx, dy = points[:, 0] - x, points[:, 1] - y
    near = dx * dx + dy * dy < (ARC_REACH + half_width) ** 2
    if not near.any():
        return math.inf
    fwd = c * dx[near] + s * dy[near]
    lat = -s * dx[near] + c * dy[near]
    travel = np.arange(1, round(ARC_REACH / ARC_STEP) + 1) * ARC_STEP
    if abs(curvature) < 1e-6:
        ax, ay = travel, np.zeros_like(travel)
    else:
        ax, ay = np.sin(curvature * travel) / curvature, (1.0 - np.cos(curvature * travel)) / curvature
    d0 = np.hypot(fwd, lat)
    d = np.hypot(fwd[:, None] - ax[None, :], lat[:, None] - ay[None, :])
    hit = ((d < half_width) & (d < d0[:, None] - 1e-9)).any(axis=0)
    if not hit.any():
        return math.inf
    return float(travel[int(np.argmax(hit))] - ARC_STEP)


def safe_speed(
    v: float, x: float, y: float, theta: float, points: FloatArray, config: PlannerConfig,
    rate: FloatArray | None = None, w: float | None = None,
) -> float:
    """The safety guarantee: cap ``v`` so the robot can stop before any obstacle point ahead.

    With ``rate`` (M,), the points' approach speeds, each point is first moved towards the robot by the
    distance it covers while the robot stops from ``v`` (``rate · (reaction_time + |v| / trans_decel)``,
    ``predict_points``): the robot brakes earlier for a point that comes at it (not in the paper).

    The corridor is the band swept by the robot's disc inflated by ``corridor_margin``; the robot must be
    able to stop, after ``reaction_time`` at its current command and then at ``trans_decel``, at least
    ``stop_margin`` short of the first point in it. A point already within the inflated disc and ahead
    (forward component > 0) gives v = 0: the robot never drives towards a point that close; it may still turn.
    With ``w`` the robot must also be able to stop short of the points on the arc it drives at (v, ``w``)
    (``arc_gap``, not in the paper): the evasive move turns at up to ``w_max`` at full speed, a circle of
    0.23 m radius that the straight corridor does not see (docs/planner.md, "Session 9").
    """
    half = config.robot_radius + config.corridor_margin
    back = v < 0.0
    if rate is not None and points.shape[0] and (rate > 0.0).any():
        t_stop = config.reaction_time + abs(v) / config.trans_decel
        points = predict_points(x, y, points, rate, t_stop, config.robot_radius)
    heading = theta + math.pi if back else theta
    gap = corridor_gap(x, y, heading, points, config.robot_radius, half)
    if w is not None and v != 0.0:
        gap = min(gap, arc_gap(x, y, heading, w / abs(v), points, half))
    gap -= config.stop_margin
    if math.isinf(gap):
        return v
    cap = stopping_speed(gap, config.trans_decel, config.reaction_time)
    return -min(-v, cap) if back else min(v, cap)


def predict_points(
    x: float, y: float, points: FloatArray, rate: FloatArray, horizon: float, radius: float
) -> FloatArray:
    """Move each point ``rate · horizon`` towards the robot's centre (not in the paper; docs/planner.md).

    ``rate`` (M,) is the point's approach speed (m/s, 0 for a static point). A point is never moved nearer than
    1 cm outside the robot's disc, so a predicted point stays a point the robot has to keep away from, not one
    already inside it (which would point eq. 10 the wrong way once it passes the centre).
    """
    dx, dy = points[:, 0] - x, points[:, 1] - y
    d = np.hypot(dx, dy)
    shift = np.minimum(rate * horizon, np.maximum(d - radius - 0.01, 0.0))
    scale = np.where(d > 0.0, (d - shift) / np.where(d > 0.0, d, 1.0), 1.0)
    out: FloatArray = np.stack((x + dx * scale, y + dy * scale), axis=1)
    return out


def capped_velocity(velocity: FloatArray, moving: NDArray[np.bool_], speed_max: float) -> FloatArray:
    """The velocities (M, 2) with their speed capped at ``speed_max`` (sonar artefacts), 0 where not ``moving``."""
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    scale = np.where(moving, np.minimum(speed, speed_max), 0.0) / np.maximum(speed, 1e-9)
    out: FloatArray = velocity * scale[:, None]
    return out


#: Copies per approaching point in ``sweep_points``, evenly spaced over the prediction horizon.
SWEEP_COPIES = 2
#: s, spacing of the copies of the safety cap's longer swept path (``PlannerConfig.safety_sweep_s``).
SWEEP_STEP = 0.25


def sweep_points(
    x: float, y: float, points: FloatArray, rate: FloatArray, velocity: FloatArray, horizon: float, radius: float,
    speed_max: float, copies: int = SWEEP_COPIES,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The points and, for each approaching one (``rate > 0``), ``copies`` copies along its velocity (speed
    capped at ``speed_max``) evenly spaced up to ``horizon`` s (by default at ``horizon / 2`` and ``horizon``):
    the path it sweeps (not in the paper; docs/planner.md).

    Copies that would fall inside the robot's disc (centre distance ≤ ``radius`` + 1 cm) are dropped, as in
    ``predict_points``. Returns the points (M + K, 2), their rates (M + K,) and velocities (M + K, 2), capped
    and zero where the rate is, a copy keeping its source's.
    """
    moving = rate > 0.0
    all_vel = capped_velocity(velocity, moving, speed_max)
    if not moving.any():
        return points, rate, all_vel
    vel = all_vel[moving]
    src, src_rate = points[moving], rate[moving]
    swept = np.concatenate([src + (k / copies) * horizon * vel for k in range(1, copies + 1)])
    copy_rate = np.tile(src_rate, copies)
    outside = np.hypot(swept[:, 0] - x, swept[:, 1] - y) > radius + 0.01
    out_pts: FloatArray = np.concatenate((points, swept[outside]))
    out_rate: FloatArray = np.concatenate((rate, copy_rate[outside]))
    out_vel: FloatArray = np.concatenate((all_vel, np.tile(vel, (copies, 1))[outside]))
    return out_pts, out_rate, out_vel


def _axis_clearance(
    x: float, y: float, theta: float, v_measured: float, points: FloatArray, velocity: FloatArray,
    config: PlannerConfig, sign: float, horizon: float = 1.5, samples: int = 16,
) -> float:
    """Smallest edge distance over ``horizon`` s between the robot, accelerating at ``trans_decel`` from
    ``v_measured`` to v_max (``sign`` +1) or −v_reverse (−1) along its axis, and ``points`` moving at
    ``velocity`` (M, 2)."""
    target = config.v_max if sign > 0.0 else -config.v_reverse
    tau = np.linspace(0.0, horizon, samples)
    a = config.trans_decel * (1.0 if target >= v_measured else -1.0)
    t_ramp = abs(target - v_measured) / config.trans_decel
    ramp = np.minimum(tau, t_ramp)
    travel = v_measured * ramp + 0.5 * a * ramp * ramp + target * (tau - ramp)
    rx, ry = x + travel * math.cos(theta), y + travel * math.sin(theta)
    qx = points[:, 0, None] + velocity[:, 0, None] * tau
    qy = points[:, 1, None] + velocity[:, 1, None] * tau
    return float(np.hypot(qx - rx, qy - ry).min()) - config.robot_radius


def evasive_command(
    x: float, y: float, theta: float, v_measured: float, points: FloatArray, rate: FloatArray,
    config: PlannerConfig, *, radius: float | None = None, sign: float = 0.0, velocity: FloatArray | None = None,
) -> tuple[float, float, float] | None:
    """The evasive move (not in the paper): ``None`` unless a threat is within ``radius``.

    A threat is a (predicted) point approaching at ``evade_rate`` or faster whose bearing θ (eq. 15) lies
    beyond ``±evade_bearing`` of the heading, i.e. beside or behind the robot. The approach rate is measured
    from the robot's current position (``ObstacleMemory.points_and_approach``), so it is the point's own
    motion, not the robot's. A threat ahead is not evaded: the safety cap stops the robot short of it and
    the field steers round it; another robot running this planner does the same, so two robots meeting
    head-on both stop instead of taking turns at evading. ``radius`` defaults to ``danger_radius``.

    The escape direction ``e`` is the sum of the unit vectors from the threats to the robot, weighted by
    1 / edge distance. The robot moves along its own axis (it needs no turn to start): forwards at ``v_max``
    when ``e`` has a forward component, backwards at ``v_reverse`` when it points behind, and along its
    current motion when ``e`` is nearly square to the heading. ``sign`` (±1) forces the direction of a
    latched evasion (0: choose). ω turns the axis of motion towards ``e`` (eq. 6's form, clamped like the
    field's ω). With ``velocity`` (M, 2), the points' velocity estimates, the direction is instead the one
    whose motion along the axis (accelerating at ``trans_decel``) keeps the larger clearance from the threats
    moving at their velocities over the next 1.5 s, when the two differ by more than 2 cm: against a mover
    coming from behind along the robot's path, for instance, backing out of its way beats running ahead of it.
    Returns ``(v, ω, sign)``; the caller still applies the stopping-distance cap.
    """
    r = config.danger_radius if radius is None else radius
    dx, dy = x - points[:, 0], y - points[:, 1]
    d = np.hypot(dx, dy)
    gap = d - config.robot_radius
    safe_d = np.maximum(d, 1e-6)
    cos_theta = -(dx * math.cos(theta) + dy * math.sin(theta)) / safe_d  # eq. 15, cos θ of each point
    closing = v_measured * cos_theta  # how fast the robot's own motion closes on each point
    danger = (rate >= config.evade_rate) & (rate > closing + config.evade_yield) & (gap < r)
    if config.evade_bearing > 0.0:
        danger &= cos_theta < math.cos(config.evade_bearing)
    if not danger.any():
        return None
    wgt = 1.0 / np.maximum(gap[danger], 0.02)
    ex = float((dx[danger] / safe_d[danger] * wgt).sum())
    ey = float((dy[danger] / safe_d[danger] * wgt).sum())
    along = ex * math.cos(theta) + ey * math.sin(theta)
    norm = math.hypot(ex, ey)
    if norm == 0.0:
        return None
    if sign == 0.0 and velocity is not None:  # the way along the axis that keeps farther from the threats' paths
        vel = velocity[danger]
        fwd = _axis_clearance(x, y, theta, v_measured, points[danger], vel, config, 1.0)
        back = _axis_clearance(x, y, theta, v_measured, points[danger], vel, config, -1.0)
        if abs(fwd - back) > 0.02:
            sign = 1.0 if fwd > back else -1.0
    if sign == 0.0:
        clear_cut = abs(along) > 0.3 * norm
        sign = (1.0 if along > 0.0 else -1.0) if clear_cut else (-1.0 if v_measured < -0.02 else 1.0)
    target = math.atan2(sign * ey, sign * ex)
    err = float(wrap_angle(target - theta))
    w = float(angular_velocity(np.array([err]), config.dt, config.w_max, config.rot_decel)[0])
    v = config.v_max if sign > 0.0 else -config.v_reverse
    return v, w, sign


class _FieldPlanner:
    """Shared step of both planners; subclasses choose the parameters X of a cycle."""

    def __init__(self, goal: tuple[float, float], config: PlannerConfig | None = None) -> None:
        self.config = config if config is not None else PlannerConfig()
        self._settings = self.config.field_settings()
        self._avoid = self.config.avoid_settings()
        self._last_w = 0.0  # the previous cycle's ω command (the mover check's turn rate now)
        self._checked: tuple[float, float] | None = None  # the mover check's choice of the previous cycle
        self.goal = (float(goal[0]), float(goal[1]))
        self._side = 0.0
        self._idle = 0
        self._evade_sign = 0.0  # direction of a held evasion (+1 forwards, −1 backwards), 0 none
        self._evade_left = 0.0  # s the evasion is still held without a new trigger
        self._psi: float | None = None  # the low-passed direction of F_total (heading_tau)
        self._mark = math.inf  # goal distance at the last progress (stall_s)
        self._since = 0.0  # s since then

    @property
    def recovering(self) -> bool:
        """The stall detector's state: no progress for ``stall_s`` s and none since (``step``)."""
        return self.config.stall_s > 0.0 and self._since >= self.config.stall_s

    @property
    def escape_side(self) -> float:
        """The latched local-minimum escape side: +1 left of the obstacle, −1 right, 0 none."""
        return self._side

    def set_goal(self, goal: tuple[float, float]) -> None:
        self.goal = (float(goal[0]), float(goal[1]))
        self._side = 0.0
        self._idle = 0
        self._evade_sign = 0.0
        self._evade_left = 0.0
        self._psi = None
        self._last_w = 0.0
        self._checked = None
        self._mark = math.inf
        self._since = 0.0

    def _progress(self, d_goal: float) -> None:
        """The stall detector: a recovery starts after ``stall_s`` s without ``stall_progress`` m of progress
        towards the goal and lasts until that progress is made."""
        cfg = self.config
        if d_goal <= self._mark - cfg.stall_progress:
            self._mark = d_goal
            self._since = 0.0
        else:
            self._since += cfg.cycle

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

    def _smoothed_w(self, fit: CycleFitness, params: FloatArray, theta: float, w_field: float) -> float:
        """Eq. 6 on a low-passed force direction ψ (not in the paper): ψ ← ψ + β · wrap(∠F_total − ψ) with
        β = cycle / (heading_tau + cycle), then ω = wrap(ψ − θ_t) / Δt with the same clamps as the field's ω."""
        cfg = self.config
        f = fit.force(params[None, :])[0]
        if f[0] == 0.0 and f[1] == 0.0:
            return w_field
        angle = math.atan2(float(f[1]), float(f[0]))
        if self._psi is None:
            self._psi = angle
        else:
            beta = cfg.cycle / (cfg.heading_tau + cfg.cycle)
            self._psi = float(wrap_angle(self._psi + beta * float(wrap_angle(angle - self._psi))))
        err = float(wrap_angle(self._psi - theta))
        return float(angular_velocity(np.array([err]), cfg.dt, cfg.w_max, cfg.rot_decel)[0])

    def _evade(
        self, x: float, y: float, theta: float, v_measured: float, pts: FloatArray, rate: FloatArray | None,
        velocity: FloatArray | None = None,
    ) -> tuple[float, float] | None:
        """The evasive move with hysteresis: triggered inside ``danger_radius``, kept while a threat stays inside
        ``danger_radius + evade_release``, and held (with its direction) ``evade_hold`` s after the last one."""
        cfg = self.config
        cmd = None
        if rate is not None:
            radius = cfg.danger_radius + (cfg.evade_release if self._evade_sign != 0.0 else 0.0)
            cmd = evasive_command(x, y, theta, v_measured, pts, rate, cfg, radius=radius, sign=self._evade_sign,
                                  velocity=velocity)
        if cmd is not None:
            self._evade_sign = cmd[2]
            self._evade_left = cfg.evade_hold
            return cmd[0], cmd[1]
        if self._evade_sign == 0.0:
            return None
        self._evade_left -= cfg.cycle
        if self._evade_left <= 0.0:
            self._evade_sign = 0.0
            return None
        return (cfg.v_max if self._evade_sign > 0.0 else -cfg.v_reverse), 0.0

    def _check(
        self, x: float, y: float, theta: float, v_measured: float, v: float, w: float, seen: FloatArray,
        rate: FloatArray, moving: NDArray[np.bool_], velocity: FloatArray,
    ) -> tuple[float, float] | None:
        """The mover check (``controller.avoid``) on the command (v, ω): ``None`` when it stands, else the
        check's command. With the safety cap on, every candidate's v is clipped to what ``safe_speed`` allows
        against every point seen, moving or not, before its rollout, so the command returned already keeps
        to the cap. ``seen``
        (M, 2) with ``rate`` (M,), ``moving`` (M,) and ``velocity`` (M, 2) as ``step`` got them; the choice
        is remembered for the next cycle's hold (``check_command``'s ``prefer``)."""
        cfg = self.config
        movers = seen[moving]
        mover_vel = capped_velocity(velocity, moving, cfg.approach_max)[moving]
        mover_vel = radial_at_least(x, y, movers, mover_vel, rate[moving], cfg.avoid_rate_min)
        if cfg.avoid_reversal:
            movers, mover_vel = with_reversals(x, y, movers, mover_vel)
        limits = None
        if cfg.safety:
            limits = (safe_speed(-cfg.v_reverse, x, y, theta, seen, cfg), safe_speed(cfg.v_max, x, y, theta, seen, cfg))
        checked = check_command(x, y, theta, v_measured, self._last_w, v, w, movers, mover_vel, seen[~moving],
                                self._avoid, self._checked, limits)
        self._checked = checked
        return checked

    def _evasion_cap(self, v: float, x: float, y: float, theta: float, seen: FloatArray, arcs: list[float]) -> float:
        """``safe_speed`` of the evasive move's ``v`` against the points seen, along the straight corridor and each
        arc of turn rate in ``arcs`` (``evade_arc``; ``safe_speed`` with ``w`` checks both): the smallest."""
        if not arcs:
            return safe_speed(v, x, y, theta, seen, self.config)
        return min((safe_speed(v, x, y, theta, seen, self.config, w=w) for w in arcs), key=abs)

    def step(
        self, x: float, y: float, theta: float, v_measured: float, obstacles: FloatArray,
        approach: FloatArray | None = None, velocity: FloatArray | None = None, *, w_measured: float | None = None,
    ) -> PlannerOutput:
        """One control cycle: pose and measured speed from odometry, obstacle points (M, 2), odometry frame.

        ``approach`` (M,), optional: how fast each point comes nearer (m/s, ``ObstacleMemory.points_and_approach``);
        approaching points are moved ``predict_s`` ahead in time (``predict_points``) before the field, the PSO
        and the safety cap see them, and one inside ``danger_radius`` triggers the evasive move. ``velocity``
        (M, 2), optional (``ObstacleMemory.points_and_motion``): then an approaching point stays where it is
        and is repeated along its own velocity at ``predict_s / 2`` and ``predict_s`` (``sweep_points``), so
        the robot keeps out of the mover's path instead of only away from the mover; with ``evade_copies``
        False the evasive move reacts to the hits alone, not to their copies (measured no better,
        docs/planner.md "13 December").

        The stall recovery (not in the paper, ``stall_s``): after ``stall_s`` s in which the robot has not come
        ``stall_progress`` m nearer its goal, eqs. 16-18 are computed with lengths in ``recovery_unit`` instead
        of ``fitness_unit`` (Path weighs 1/u² more against Σ Dist_j: 11 times for 0.3) until it has, in the
        cycles in which nothing is seen moving (``recovery_static``). In metres φ2's Σ 1/d keeps the robot out
        of a gap of 0.8 m between two obstacles for good (paper-fig4b's r2, docs/planner.md "Stall recovery").

        With ``safety_sweep_s`` > 0 (off) the safety cap alone also sees each approaching point repeated along
        its velocity every ``SWEEP_STEP`` s up to that many seconds ahead (docs/planner.md, "13 December, night").

        ``w_measured`` (rad/s, optional): the robot's measured turn rate. With ``evade_arc`` the evasive move's
        speed is capped so the robot can stop short of the points on the arc of its command and, given
        ``w_measured``, on the arc it is turning on now (its turn rate changes at 100 °/s² at most).
        """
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
        if cfg.stall_s > 0.0:
            self._progress(d_goal)
        if velocity is not None:
            velocity = np.asarray(velocity, dtype=np.float64).reshape(-1, 2)
        rate = None if approach is None else np.minimum(np.asarray(approach, dtype=np.float64), cfg.approach_max)
        seen = pts
        vel: FloatArray | None = None
        moving: NDArray[np.bool_] | None = None
        seen_rate = np.zeros(0)
        if rate is not None and rate.shape[0] == pts.shape[0] and (rate > cfg.approach_min).any():
            moving = rate > cfg.approach_min
            rate = seen_rate = np.where(moving, rate, 0.0)
            if velocity is not None and cfg.sweep:
                pts, rate, vel = sweep_points(
                    x, y, pts, rate, velocity, cfg.predict_s,
                    cfg.robot_radius, cfg.approach_max,
                )
            else:
                pts = predict_points(x, y, pts, rate, cfg.predict_s, cfg.robot_radius)
        else:
            rate = None
        recovery = self.recovering and (moving is None or not cfg.recovery_static)
        unit = cfg.recovery_unit if recovery else cfg.fitness_unit
        fit = CycleFitness(
            x, y, theta, v_measured, self.goal, pts, self._settings,
            phi1=cfg.phi1 / unit, phi2=cfg.phi2 * unit, m_nearest=cfg.pso.m_nearest,
            horizon_steps=cfg.horizon_steps,
            escape_side=self._side if cfg.escape else None, obstacle_separation=cfg.obstacle_separation,
        )
        params, fitness_value, evaluations = self._choose(fit)
        v_arr, w_arr, _, side_arr = fit.controls(params[None, :])
        v_field, w_field = float(v_arr[0]), float(w_arr[0])
        self._latch(float(side_arr[0]))
        if cfg.heading_tau > 0.0:
            w_field = self._smoothed_w(fit, params, theta, w_field)
        v, w = v_field, w_field
        evading = False
        if cfg.evade:
            if cfg.evade_copies or vel is None:  # vel: the points were swept (sweep_points)
                cmd = self._evade(x, y, theta, v_measured, pts, rate, vel if cfg.evade_velocity else None)
            else:  # only where the sonar saw the threats, not the swept copies along their velocity
                cmd = self._evade(x, y, theta, v_measured, seen, seen_rate,
                                  velocity if cfg.evade_velocity else None)
            if cmd is not None:
                v, w = cmd
                evading = True
                if cfg.safety:  # the way out must be free where things are now; the other way if it is not
                    arcs = ([w] + ([] if w_measured is None else [w_measured])) if cfg.evade_arc else []
                    v = self._evasion_cap(v, x, y, theta, seen, arcs)
                    other = self._evasion_cap(-cfg.v_reverse if v_field >= 0.0 and v >= 0.0 else cfg.v_max,
                                              x, y, theta, seen, arcs)
                    if abs(v) < 0.05 and abs(other) > abs(v):
                        v = other
        if cfg.goal_approach and not evading:
            v = min(v, stopping_speed(d_goal - 0.5 * cfg.goal_tolerance, cfg.trans_decel, cfg.reaction_time))
        if cfg.safety and not evading:
            cap_pts, cap_rate = pts, rate
            if cfg.safety_sweep_s > 0.0 and moving is not None and velocity is not None:
                cap_pts, cap_rate, _ = sweep_points(
                    x, y, seen, seen_rate, velocity, cfg.safety_sweep_s,
                    cfg.robot_radius, cfg.approach_max, copies=max(1, math.ceil(cfg.safety_sweep_s / SWEEP_STEP)),
                )
            v = safe_speed(v, x, y, theta, cap_pts, cfg, cap_rate if cfg.safety_rate else None)
        if cfg.avoid and not evading and moving is not None and velocity is not None:
            checked = self._check(x, y, theta, v_measured, v, w, seen, seen_rate, moving, velocity)
            if checked is not None:
                v, w = checked
                evading = True
        else:
            self._checked = None
        self._last_w = w
        p = params.tolist()
        return PlannerOutput(
            v=v, w=w, reached=False, params=(p[0], p[1], p[2], p[3], p[4]), fitness=fitness_value,
            nearest=fit.nearest_edge_distance, n_points=int(pts.shape[0]), goal_distance=d_goal,
            v_field=v_field, w_field=w_field, limited=abs(v) < abs(v_field), evaluations=evaluations,
            evading=evading, recovering=recovery,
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
