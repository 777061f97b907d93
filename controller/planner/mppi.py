"""A sampling model-predictive controller beside DC-F²: MPPI (model predictive path integral control).

Not in the paper. Every cycle ``MppiPlanner.step`` samples ``samples`` sequences of ``horizon_steps`` controls
(v, ω) around the last cycle's solution shifted by one cycle (the warm start), limits each to the robot's model,
rolls each out through the unicycle of eq. 4 and scores it by its named costs (``controller.planner.mppi_kernel``,
compiled). The new solution is the soft-max weighted mean of the sequences, weights ``exp(−(S − min S) / λ)``;
its first control is the command, after the same goal approach and safety cap as DC-F²'s
(``controller.planner.safety.capped_speed``). docs/planner.md, "MPPI", describes the costs and the settings.

The samples: the warm start itself, the escape sequences (``ESCAPES``: v brought at the robot's deceleration
to a stop or to −v_reverse, backing off, while ω is brought to 0 or ±``brake_turn``), and the rest the warm
start plus Gaussian noise of ``noise_v`` and ``noise_w``, drawn from the planner's seeded generator. The
fallback: when every sample collides, the cheapest sample is the solution, the escape sequences among them;
the collision cost grows the earlier the collision comes, so that is the one whose first contact comes
latest (against a static point, typically braking; against something coming at the robot, backing or turning
away). When the weighted mean collides but a sample does not, the cheapest sample is the solution too.

Moving points (a nonzero velocity from the tracker or the memory, capped at ``prediction.approach_max``; with
an approach rate and no velocity, that rate towards the robot) are moved along their velocity in the rollouts
with a radius that grows by ``moving_growth`` per second; the rest are static. With ``prediction.enabled``
false every point is static. Only points within reach of the rollouts enter them (``reach``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from controller.planner.output import PlannerOutput
from controller.planner.prediction import Prediction, capped_velocity, predict
from controller.planner.safety import capped_speed

if TYPE_CHECKING:
    from controller.planner.config import PlannerConfig

__all__ = ["ESCAPES", "MppiPlanner", "MppiSettings", "compiled_kernel", "moving_points", "shifted"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: The escape sequences: (the speed they are brought to, in units of v_reverse: 0 stop, −1 back off; the turn rate,
#: in units of ``brake_turn``).
ESCAPES: tuple[tuple[float, float], ...] = ((0.0, 0.0), (0.0, 1.0), (0.0, -1.0), (-1.0, 0.0), (-1.0, 1.0),
                                            (-1.0, -1.0))


@dataclass(frozen=True, slots=True)
class MppiSettings:
    """The sampling, the soft-max and the weights of the MPPI planner's costs (``mppi.*``)."""

    samples: int = 256  # K rollouts per cycle (the warm start and the escape sequences among them)
    horizon_steps: int = 28  # T steps per rollout
    dt: float = 0.1  # s per rollout step: a 2.8 s horizon
    noise_v: float = 0.1  # m/s, standard deviation of the sampled v around the warm start
    noise_w: float = 0.6  # rad/s, likewise of ω
    temperature: float = 0.1  # λ of the soft-max
    goal_weight: float = 1.0  # the mean distance to the goal along the rollout
    goal_terminal: float = 1.0  # ... plus this times the distance at its end
    collision_weight: float = 1000.0  # a rollout that comes within the robot's radius of a point
    clearance_weight: float = 1.0  # the clearance below the margin
    clearance_margin: float = 0.25  # m, edge distance below which the clearance cost grows
    moving_growth: float = 0.1  # m/s, a moving point's radius grows this much per second of the rollout
    smooth_weight: float = 0.05  # Δv, Δω between steps and against the last command
    forward_weight: float = 1.0  # v < 0
    stop_weight: float = 0.5  # speeds below stop_speed farther than stop_far from the goal
    stop_far: float = 0.5  # m
    stop_speed: float = 0.05  # m/s
    brake_turn: float = 0.5  # rad/s, the escape sequences' turn rate

    def __post_init__(self) -> None:
        if self.samples < len(ESCAPES) + 2:
            raise ValueError(f"mppi.samples must be at least {len(ESCAPES) + 2} (the warm start, "
                             f"{len(ESCAPES)} escape sequences and one sampled), got {self.samples}")
        if self.horizon_steps < 1:
            raise ValueError(f"mppi.horizon_steps must be at least 1, got {self.horizon_steps}")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"mppi.{f.name} must be finite, got {value}")
        for name in ("dt", "temperature", "clearance_margin", "stop_speed"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"mppi.{name} must be positive, got {getattr(self, name)}")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and value < 0.0:
                raise ValueError(f"mppi.{f.name} must be non-negative, got {value}")

    @property
    def horizon(self) -> float:
        """s, the rollouts' length."""
        return self.horizon_steps * self.dt


def compiled_kernel() -> ModuleType:
    """``controller.planner.mppi_kernel``, imported and warmed up on the first call (numba loads there)."""
    from controller.planner import mppi_kernel
    mppi_kernel.warm_up()
    return mppi_kernel


def shifted(u: FloatArray, steps: float) -> FloatArray:
    """The sequence ``u`` (T, 2) advanced by ``steps`` (a fraction: linear interpolation), its last control held."""
    n = u.shape[0]
    at = np.minimum(np.arange(n) + steps, n - 1.0)
    i = np.floor(at).astype(np.int64)
    j = np.minimum(i + 1, n - 1)
    f = (at - i)[:, None]
    out: FloatArray = u[i] * (1.0 - f) + u[j] * f
    return out


def moving_points(
    x: float, y: float, points: FloatArray, approach: FloatArray | None, velocity: FloatArray | None,
    speed_max: float, approach_min: float,
) -> tuple[FloatArray, BoolArray]:
    """The velocity (M, 2) of each point, capped at ``speed_max`` (zero for a static one), and which move.

    A point moves when its velocity is nonzero; without ``velocity``, when its ``approach`` rate exceeds
    ``approach_min``, at that rate towards the robot at (x, y).
    """
    m = points.shape[0]
    if velocity is not None and np.shape(velocity) == (m, 2):
        vel = np.asarray(velocity, dtype=np.float64)
    elif approach is not None and np.shape(approach) == (m,):
        rate = np.where(np.asarray(approach, dtype=np.float64) > approach_min, approach, 0.0)
        to_robot = np.stack((x - points[:, 0], y - points[:, 1]), axis=1)
        vel = to_robot * (rate / np.maximum(np.hypot(to_robot[:, 0], to_robot[:, 1]), 1e-9))[:, None]
    else:
        return np.zeros((m, 2)), np.zeros(m, dtype=bool)
    moving = np.hypot(vel[:, 0], vel[:, 1]) > 0.0
    return capped_velocity(vel, moving, speed_max), moving


def ramp(start: float, target: FloatArray, change: FloatArray) -> FloatArray:
    """From ``start`` towards each ``target`` (E, 1) by at most ``change`` (T,), the change each step's time allows:
    (E, T)."""
    out: FloatArray = start + np.clip(target - start, -change, change)
    return out


@dataclass(frozen=True, slots=True)
class _Solution:
    """One cycle's chosen sequence (T, 2), limited to the robot, and its cost."""

    controls: FloatArray
    cost: float


class MppiPlanner:
    """MPPI behind the ``Planner`` protocol: ``MppiPlanner(goal, config, rng)``, ``set_goal``, ``step``."""

    def __init__(self, goal: tuple[float, float], config: PlannerConfig | None = None,
                 rng: np.random.Generator | None = None) -> None:
        if config is None:
            from controller.planner.config import PlannerConfig
            config = PlannerConfig()
        self.config = config
        self.settings = s = config.mppi
        self.robot = r = config.robot.model()
        self.goal = (float(goal[0]), float(goal[1]))
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._kernel = compiled_kernel()  # compiled or loaded now, not in the first control cycle
        self._u = np.zeros((s.horizon_steps, 2))  # the solution: the next cycle's warm start
        self._last = (0.0, 0.0)  # the last command (v, ω)
        self._buffer = np.empty((s.samples, s.horizon_steps, 2))  # the samples, every cycle
        self._escapes = np.array([(speed * r.v_reverse, turn * s.brake_turn) for speed, turn in ESCAPES])
        elapsed = np.arange(1, s.horizon_steps + 1) * s.dt
        self._change = (r.trans_decel * elapsed, r.rot_decel * elapsed)  # the most v and ω change in that time

    @property
    def reach(self) -> float:
        """m, how far from the robot a point can matter to a rollout: ``v_max · horizon + radius + margin``."""
        return self.robot.v_max * self.settings.horizon + self.robot.radius + self.settings.clearance_margin

    def set_goal(self, goal: tuple[float, float]) -> None:
        self.goal = (float(goal[0]), float(goal[1]))
        self._reset()

    def _reset(self) -> None:
        self._u = np.zeros((self.settings.horizon_steps, 2))
        self._last = (0.0, 0.0)

    def step(
        self, x: float, y: float, theta: float, v_measured: float, obstacles: FloatArray,
        approach: FloatArray | None = None, velocity: FloatArray | None = None, *, w_measured: float | None = None,
    ) -> PlannerOutput:
        """One control cycle, on the inputs of ``FieldPlanner.step``: the optimisation, then the goal approach and
        the safety cap."""
        cfg = self.config
        pts = np.asarray(obstacles, dtype=np.float64).reshape(-1, 2)
        d_goal = math.hypot(self.goal[0] - x, self.goal[1] - y)
        nearest = float(np.hypot(pts[:, 0] - x, pts[:, 1] - y).min()) - self.robot.radius if len(pts) else math.inf
        if d_goal <= cfg.goal_tolerance:
            self._reset()
            return PlannerOutput(
                v=0.0, w=0.0, reached=True, params=cfg.fixed_params, fitness=math.nan, nearest=nearest,
                n_points=int(pts.shape[0]), goal_distance=d_goal, v_field=0.0, w_field=0.0, limited=False,
                evaluations=0,
            )
        scene = predict(x, y, pts, approach, velocity, cfg.prediction, self.robot.radius)  # for the safety cap
        static, moving = self._rollout_points(x, y, pts, approach, velocity)
        w0 = w_measured if w_measured is not None else self._last[1]
        solution = self._optimise(x, y, theta, v_measured, w0, static, moving)
        v_opt, w_opt = float(solution.controls[0, 0]), float(solution.controls[0, 1])
        v = self._capped(v_opt, x, y, theta, d_goal, scene)
        self._last = (v, w_opt)
        return PlannerOutput(
            v=v, w=w_opt, reached=False, params=cfg.fixed_params, fitness=solution.cost, nearest=nearest,
            n_points=int(static.shape[0] + moving.shape[0]), goal_distance=d_goal, v_field=v_opt, w_field=w_opt,
            limited=abs(v) < abs(v_opt), evaluations=self.settings.samples,
        )

    def _capped(self, v: float, x: float, y: float, theta: float, d_goal: float, scene: Prediction) -> float:
        """The goal approach and the safety cap, as ``FieldPlanner`` applies them."""
        return capped_speed(self.config, self.robot, v, x, y, theta, d_goal, scene.points, scene.rate)

    def _rollout_points(self, x: float, y: float, pts: FloatArray, approach: FloatArray | None,
                        velocity: FloatArray | None) -> tuple[FloatArray, FloatArray]:
        """The static points (M, 2) and moving ones (N, 4: x, y, vx, vy) within ``reach`` of a rollout."""
        pred = self.config.prediction
        d = np.hypot(pts[:, 0] - x, pts[:, 1] - y)
        if not pred.enabled:
            return pts[d < self.reach], np.zeros((0, 4))
        vel, moving = moving_points(x, y, pts, approach, velocity, pred.approach_max, pred.approach_min)
        travel = np.hypot(vel[:, 0], vel[:, 1]) * self.settings.horizon
        static = pts[~moving & (d < self.reach)]
        near = moving & (d - travel < self.reach)
        return static, np.concatenate((pts[near], vel[near]), axis=1)

    def _samples(self, nominal: FloatArray, v0: float, w0: float) -> FloatArray:
        """The K sequences (K, T, 2): the warm start, the escape sequences, then the warm start plus noise."""
        s = self.settings
        out = self._buffer
        out[0] = nominal
        e = len(ESCAPES)
        out[1:e + 1, :, 0] = ramp(v0, self._escapes[:, :1], self._change[0])
        out[1:e + 1, :, 1] = ramp(w0, self._escapes[:, 1:], self._change[1])
        noisy = out[e + 1:]
        self._rng.standard_normal(out=noisy)
        noisy *= (s.noise_v, s.noise_w)
        noisy += nominal
        return out

    def _optimise(self, x: float, y: float, theta: float, v0: float, w0: float, static: FloatArray,
                  moving: FloatArray) -> _Solution:
        """The soft-max weighted mean of the samples around the shifted warm start; the fallbacks of the module
        docstring. The solution is the next cycle's warm start."""
        s, k = self.settings, self._kernel
        nominal = shifted(self._u, self.config.cycle / s.dt)
        c, st, mv = k.pack(x, y, theta, v0, w0, self._last, self.goal, s, self.robot, static, moving)
        u, cost, first = k.rollouts(self._samples(nominal, v0, w0), c, st, mv)
        n = s.horizon_steps
        if (first < n).all():
            best = int(np.argmin(cost))
            solution = _Solution(u[best].copy(), float(cost[best]))
        else:
            weights = np.exp(-(cost - cost.min()) / s.temperature)
            mean = np.tensordot(weights / weights.sum(), u, axes=1)
            mean_u, mean_cost, mean_first = k.rollouts(mean[None], c, st, mv)
            solution = _Solution(mean_u[0], float(mean_cost[0]))
            if mean_first[0] < n:
                best = int(np.argmin(np.where(first < n, np.inf, cost)))
                solution = _Solution(u[best].copy(), float(cost[best]))
        self._u = solution.controls
        return solution
