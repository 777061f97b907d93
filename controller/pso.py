"""The per-cycle particle swarm of DC-F² (paper §III-C, eqs. 4 and 16-19).

Every cycle a swarm searches X = [k_r, k_v, k_f, Q, k_dmin] (eq. 19) inside ``PsoBounds``. A particle's
fitness (``CycleFitness``) is computed from the current obstacle points: its parameters give a control
(v, ω) through the field (eqs. 5-15), eq. 4 predicts the robot's position after Δt, and the fitness is
``φ1 · Path + φ2 · Σ_j Dist_j`` (eqs. 16-18) over the ``m`` obstacle points nearest to the robot.

``ParticleSwarm`` is a global-best PSO with Clerc's constriction coefficients written in inertia form
(w = 0.7298, c1 = c2 = 1.49618), velocity clamping, positions clipped to the bounds, and a warm start: the
previous cycle's best is seeded as particle 0, so the returned fitness is never worse than the warm start's
fitness in the current cycle. All work is vectorized over particles and obstacle points; the only Python
loop is over iterations. Buffers are allocated once in the constructor.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller.field import (
    FieldSettings,
    direction_floor,
    escape_force,
    field_control,
    field_force,
    obstacle_geometry,
)

__all__ = [
    "DEFAULT_BOUNDS",
    "CycleFitness",
    "ParticleSwarm",
    "PsoBounds",
    "PsoResult",
    "PsoSettings",
    "dist_cost",
    "fitness",
    "path_cost",
    "predict_position",
]

FloatArray = NDArray[np.float64]
Fitness = Callable[[FloatArray], FloatArray]

PARAM_NAMES: tuple[str, ...] = ("k_r", "k_v", "k_f", "Q", "k_dmin")

_absolute, _add, _arctan2, _copysign, _cos = np.absolute, np.add, np.arctan2, np.copysign, np.cos
_divide, _exp, _greater, _matmul, _maximum = np.divide, np.exp, np.greater, np.matmul, np.maximum


def _c(value: float) -> FloatArray:
    """A 0-d array: cheaper than a Python float as a ufunc operand."""
    return np.array(value, dtype=np.float64)


_ONE, _ZERO, _EPS = _c(1.0), _c(0.0), _c(1e-3)
_less, _minimum, _multiply, _not_equal = np.less, np.minimum, np.multiply, np.not_equal
_sin, _sqrt, _subtract = np.sin, np.sqrt, np.subtract
_max_reduce, _add_reduce, _putmask, _np_copyto = np.maximum.reduce, np.add.reduce, np.putmask, np.copyto


@dataclass(frozen=True, slots=True)
class PsoBounds:
    """Box bounds of X = [k_r, k_v, k_f, Q, k_dmin] (eq. 19); every value must be positive, ``k_dmin < 1``."""

    lower: tuple[float, float, float, float, float]
    upper: tuple[float, float, float, float, float]

    def __post_init__(self) -> None:
        if len(self.lower) != 5 or len(self.upper) != 5:
            raise ValueError("bounds need five values: k_r, k_v, k_f, Q, k_dmin")
        for name, lo, hi in zip(PARAM_NAMES, self.lower, self.upper, strict=True):
            if not 0.0 < lo <= hi:
                raise ValueError(f"bound of {name}: need 0 < lower <= upper, got [{lo}, {hi}]")
        if self.upper[4] >= 1.0:
            raise ValueError("k_dmin must stay below 1 (eq. 12)")

    def arrays(self) -> tuple[FloatArray, FloatArray]:
        return np.array(self.lower, dtype=np.float64), np.array(self.upper, dtype=np.float64)

    def contains(self, x: FloatArray) -> bool:
        lo, hi = self.arrays()
        return bool(np.all((x >= lo) & (x <= hi)))


#: Default search box (docs/planner.md explains each range).
#: k_r ∈ [1, 6]: at full speed the lobe reaches 0.4-2.4 m ahead for k_v = 1.5;
#: k_v ∈ [1.1, 3]: E_r ≤ 0.91 at v_max so the eq. 14 clip rarely binds, and the field never vanishes;
#: k_f ∈ [1, 30]: at most F_max, so eq. 11 never decreases when an obstacle enters D_min;
#: Q ∈ [1, 20]: the attraction stays comparable to the band's repulsion;
#: k_dmin ∈ [0.1, 0.6]: a band always remains between D_min and D_max.
DEFAULT_BOUNDS = PsoBounds(lower=(1.0, 1.1, 1.0, 1.0, 0.1), upper=(6.0, 3.0, 30.0, 20.0, 0.6))


@dataclass(frozen=True, slots=True)
class PsoSettings:
    """Swarm size, iterations, the m of eq. 18 and the update coefficients."""

    particles: int = 16
    iterations: int = 8
    m_nearest: int = 5
    w: float = 0.7298
    c1: float = 1.49618
    c2: float = 1.49618
    v_clamp: float = 0.25  # fraction of each bound's width per iteration

    def __post_init__(self) -> None:
        if self.particles < 1 or self.iterations < 1 or self.m_nearest < 1:
            raise ValueError("particles, iterations and m_nearest must be at least 1")
        if not 0.0 < self.v_clamp <= 1.0:
            raise ValueError("v_clamp must lie in (0, 1]")


@dataclass(frozen=True, slots=True)
class PsoResult:
    """Best parameter vector found, its fitness and the number of fitness evaluations (particles)."""

    best: FloatArray
    fitness: float
    evaluations: int


def predict_position(
    x: float, y: float, theta_t: float, v: FloatArray, w: FloatArray, dt: float, steps: int = 1
) -> tuple[FloatArray, FloatArray]:
    """Eq. 4 applied ``steps`` times with the particle's constant control (v, ω).

    One step is the paper's eq. 4: ``x_{t+1} = x_t + v cos θ_t Δt``, ``y_{t+1} = y_t + v sin θ_t Δt``,
    ``θ_{t+1} = θ_t + ω Δt``. After n steps ``x_n = x_t + v Δt Σ_{i<n} cos(θ_t + i ω Δt)`` (likewise y).
    A single step moves along the current heading, so it does not depend on ω at all; more steps let the
    fitness see where the particle's turn leads (docs/planner.md explains the default).
    """
    v = np.asarray(v, dtype=np.float64)
    step = v * dt
    if steps == 1:
        return x + step * math.cos(theta_t), y + step * math.sin(theta_t)
    # Σ_{i<n} e^{j(θ + iα)} = e^{j(θ + (n−1)α/2)} · sin(nα/2) / sin(α/2), α = ωΔt (→ n as α → 0)
    half = 0.5 * np.asarray(w, dtype=np.float64) * dt
    s_half = np.sin(half)
    small = np.abs(s_half) < 1e-9
    gain = np.where(small, float(steps), np.sin(steps * half) / np.where(small, 1.0, s_half))
    mid = theta_t + (steps - 1) * half
    reach = step * gain
    return x + reach * np.cos(mid), y + reach * np.sin(mid)


def path_cost(xp: FloatArray, yp: FloatArray, goal: tuple[float, float]) -> FloatArray:
    """Eq. 16: ``Path = sqrt((x − x_tg)² + (y − y_tg)²)`` at the predicted position; ``(P,)``."""
    out: FloatArray = np.hypot(xp - goal[0], yp - goal[1])
    return out


def dist_cost(xp: FloatArray, yp: FloatArray, nearest: FloatArray, eps: float = 1e-3) -> FloatArray:
    """Eq. 17 summed over j: ``Σ_j 1 / |p − A_j|`` over the m nearest points ``nearest`` (m, 2); ``(P,)``.

    A distance below ``eps`` counts as ``eps`` (the term stays finite). No points gives 0.
    """
    if nearest.shape[0] == 0:
        return np.zeros(np.shape(xp))
    d = np.hypot(xp[:, None] - nearest[:, 0], yp[:, None] - nearest[:, 1])
    out: FloatArray = (1.0 / np.maximum(d, eps)).sum(axis=1)
    return out


def fitness(path: FloatArray, dist_sum: FloatArray, phi1: float, phi2: float) -> FloatArray:
    """Eq. 18: ``fitness = φ1 · Path + φ2 · Σ_j Dist_j`` (to minimize)."""
    out: FloatArray = phi1 * path + phi2 * dist_sum
    return out


class _Buffers:
    """Work arrays of ``CycleFitness`` for one swarm size P, laid out (point, particle) so that per-particle
    rows broadcast without reshaping; allocated on the first call with that P."""

    __slots__ = (
        "a", "ae", "bb", "coef", "d", "dist", "dk", "er", "err", "f", "fx", "fy", "gain", "half", "hs", "jmid", "lim",
        "mag", "mask", "mid", "mr", "msk", "num", "omk", "p", "path", "pt", "rows", "sh", "snh", "v", "w", "work",
        "z", "zd", "zm",
    )

    def __init__(self, p: int, m: int, k: int) -> None:
        self.p = p
        # rows 0..m−1: |F_rep,j|; rows m..m+4: X transposed (k_r, k_v, k_f, Q, k_dmin); U_T @ work is F_total
        self.work = np.empty((m + 5, p))
        self.mag = self.work[:m]
        self.pt = self.work[m:]
        self.rows = tuple(self.pt)
        self.a, self.ae, self.bb, self.coef, self.dist, self.err, self.gain = (np.empty(p) for _ in range(7))
        self.lim, self.mr, self.num, self.omk, self.path, self.v, self.w = (np.empty(p) for _ in range(7))
        self.er = np.empty(p)
        self.hs = np.empty((2, p))  # α/2 and nα/2, then their sines
        self.half, self.snh = self.hs[0], self.hs[1]
        self.sh = np.empty(p)
        self.msk = np.empty(p, dtype=bool)
        self.d = np.empty((m, p))
        self.mask = np.empty((m, p), dtype=bool)
        self.f = np.empty((2, p))
        self.fx, self.fy = self.f[0], self.f[1]
        self.z = np.empty(p, dtype=np.complex128)
        self.zm = np.empty(p, dtype=np.complex128)
        self.zd = np.empty((k, p), dtype=np.complex128)
        self.dk = np.empty((k, p))
        self.jmid = np.zeros(p, dtype=np.complex128)
        self.mid = self.jmid.imag


class CycleFitness:
    """The fitness of eq. 18 for one control cycle: the robot state and obstacle points are fixed.

    ``controls(X)`` gives the field's (v, ω, max |F_rep|) for parameter vectors X (P, 5); calling the object
    gives the fitness (P,).

    Calling the object is the hot path of the swarm (one call per iteration), so it is a fused version of
    ``controls`` + ``predict_position`` + eqs. 16-18: everything that does not depend on the particle is done
    once here (the m-nearest selection, the floor of eq. 13, the attraction's direction), the work arrays are
    reused, eq. 13 is evaluated as 1 / D_max (fewer (M, P) operations), and the force is expressed in the
    robot's frame (x ahead, y to the left), where ``∠F_total − θ_t`` is ``atan2`` of the force directly (no
    wrap). The predicted position, the goal and the nearest points are complex numbers x + jy, so eq. 4's sum
    and eqs. 16-17 are a few complex operations. The results equal the plain composition (``reference``) up to
    rounding (relative
    differences of a few 1e-14 at most; tests/test_pso.py compares them).
    """

    __slots__ = (
        "_buf", "_consts", "_cos_col", "_geometry", "_goal", "_goal_c", "_heading", "_inv_floor", "_nearest",
        "_nearest_c", "_neg_dj", "_phi1", "_phi2", "_settings", "_state", "_steps", "_u_t", "escape_side",
    )

    def __init__(
        self,
        x: float,
        y: float,
        theta_t: float,
        v_r: float,
        goal: tuple[float, float],
        points: FloatArray,
        settings: FieldSettings,
        *,
        phi1: float = 0.3,
        phi2: float = 0.7,
        m_nearest: int = 5,
        horizon_steps: int = 1,
        escape_side: float | None = None,
    ) -> None:
        self.escape_side = escape_side
        self._state = (x, y, theta_t, v_r)
        self._goal = goal
        self._settings = settings
        self._phi1, self._phi2 = phi1, phi2
        self._steps = horizon_steps
        self._geometry = g = obstacle_geometry(x, y, theta_t, points, settings.r_r)
        n = points.shape[0]
        if n > m_nearest:
            idx = np.argpartition(g.centre, m_nearest - 1)[:m_nearest]
            self._nearest: FloatArray = points[idx]
        else:
            self._nearest = points
        # per-cycle, particle-independent parts of the fused evaluation (robot frame: rotate by −θ_t)
        s = settings
        c, sn = math.cos(theta_t), math.sin(theta_t)
        # scalars as 0-d arrays: a ufunc converts a Python float on every call
        k_rot = None if s.rot_decel is None else _c(2.0 * s.rot_decel)
        self._consts = (
            _c(max(abs(v_r), s.v_floor)), _c(s.v_max), _c(s.e_r_max), _c(s.r_r), _c(s.f_max), _c(s.dt), _c(s.w_max),
            k_rot, _c(s.v_max * s.dt), _c(0.5 * s.dt), _c(0.5 * s.dt * (horizon_steps - 1)), _c(float(horizon_steps)),
            _c(theta_t), _c(phi1), _c(phi2), s.heading_slowdown,
        )
        # eq. 13's floor as a ceiling of 1 / D_max
        self._inv_floor: FloatArray | float | None = None
        with np.errstate(divide="ignore"):
            if s.d_max_floor_side != s.d_max_floor:
                self._inv_floor = 1.0 / direction_floor(g.cos_theta, s.d_max_floor, s.d_max_floor_side)[:, None]
            elif s.d_max_floor > 0.0:
                self._inv_floor = _c(1.0 / s.d_max_floor)
        dx, dy = goal[0] - x, goal[1] - y
        dist = math.hypot(dx, dy)
        ax, ay = (dx / dist, dy / dist) if dist > 0.0 else (0.0, 0.0)
        u_t = np.zeros((2, n + 5))  # eq. 10's units, then the attraction's direction in the Q column
        u_t[0, :n] = g.units[:, 0] * c + g.units[:, 1] * sn
        u_t[1, :n] = g.units[:, 1] * c - g.units[:, 0] * sn
        u_t[:, n + 3] = (ax * c + ay * sn + 0.0, ay * c - ax * sn + 0.0)
        self._u_t = u_t
        self._cos_col = g.cos_theta[:, None].copy()
        self._neg_dj = -g.d_j[:, None]
        # eq. 4's prediction and eqs. 16-17 stay in the world frame, as complex numbers x + jy
        # relative to the robot's position p: the prediction gives p' − p
        self._goal_c = np.array(complex(goal[0] - x, goal[1] - y))
        self._nearest_c = ((self._nearest[:, 0] - x) + 1j * (self._nearest[:, 1] - y))[:, None]
        self._heading = np.array(complex(c, sn))
        self._buf: _Buffers | None = None

    @property
    def nearest_edge_distance(self) -> float:
        """Smallest D_j (m) among the points, ``inf`` with none."""
        g = self._geometry
        return float(g.d_j.min()) if g.count else math.inf

    def controls(self, params: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(v, ω, max |F_rep|, escape side) for parameter vectors (P, 5)."""
        x, y, theta_t, v_r = self._state
        return field_control(
            params, x, y, theta_t, v_r, self._goal, self._geometry, self._settings, self.escape_side
        )

    def force(self, params: FloatArray) -> FloatArray:
        """F_total (eq. 5, with the escape) for parameter vectors (P, 5): (P, 2)."""
        x, y, _theta_t, v_r = self._state
        f_tot, _max_rep, _side = field_force(
            params, x, y, v_r, self._goal, self._geometry, self._settings, self.escape_side
        )
        return f_tot

    def reference(self, params: FloatArray) -> FloatArray:
        """The fitness as the plain composition of ``controls``, ``predict_position`` and eqs. 16-18."""
        x, y, theta_t, _ = self._state
        v, w, _max_rep, _side = self.controls(params)
        xp, yp = predict_position(x, y, theta_t, v, w, self._settings.dt, self._steps)
        return fitness(path_cost(xp, yp, self._goal), dist_cost(xp, yp, self._nearest), self._phi1, self._phi2)

    def __call__(self, params: FloatArray) -> FloatArray:
        # ufuncs with a positional out (cheaper than out= or in-place operators at these sizes); np.minimum and
        # np.maximum take out= (a positional out is deprecated there and warns)
        m = self._geometry.count
        if m == 0:
            return self.reference(params)
        params = np.asarray(params, dtype=np.float64)
        p = params.shape[0]
        b = self._buf
        if b is None or b.p != p:
            b = self._buf = _Buffers(p, m, self._nearest.shape[0])
        (
            speed, v_max, e_r_max, r_r, f_max, dt, w_max, k_rot, v_max_dt, half_dt, mid_dt, n_c, theta, phi1, phi2,
            slowdown,
        ) = self._consts
        _np_copyto(b.pt, params.T)
        k_r, k_v, k_f, _q, k_dmin = b.rows
        # eq. 14: E_r = min(v_r / (v_max k_v), e_r_max)
        er = _multiply(k_v, v_max, b.er)
        _divide(speed, er, er)
        _minimum(er, e_r_max, out=er)
        # eq. 13 as 1 / D_max = 1/num − (E_r/num) cos θ, num = k_r E_r R_r; its floor caps 1 / D_max
        num = _multiply(k_r, er, b.num)
        _multiply(num, r_r, num)
        a = _divide(_ONE, num, b.a)
        bb = _multiply(er, a, b.bb)
        inv = _multiply(self._cos_col, bb, b.d)  # (M, P)
        _subtract(a, inv, inv)
        if self._inv_floor is not None:
            _minimum(inv, self._inv_floor, out=inv)
        # eqs. 11-12: t = (D_max − D_j) / D_max = ratio · (1 − k_dmin);
        # |F_rep| = k_f · max(ratio, 0), F_max where ratio > 1 (t > 1 − k_dmin)
        t = _multiply(self._neg_dj, inv, inv)
        _add(t, _ONE, t)
        omk = _subtract(_ONE, k_dmin, b.omk)
        coef = _divide(k_f, omk, b.coef)
        mag = b.mag
        _maximum(t, _ZERO, out=mag)
        _multiply(mag, coef, mag)
        _putmask(mag, _greater(t, omk, b.mask), f_max)
        max_rep = _max_reduce(mag, axis=0, out=b.mr)
        # eq. 5 in the robot frame: one product gives Σ_j |F_rep,j| u_j + Q · goal direction
        f, fx, fy = b.f, b.fx, b.fy
        if self.escape_side is None:
            _matmul(self._u_t, b.work, f)
        else:
            u = self._u_t
            f_tot, _sides = escape_force(np.multiply.outer(_q, u[:, m + 3]), (u[:, :m] @ mag).T, self.escape_side)
            _np_copyto(f, f_tot.T)
        _add(fx, _ZERO, fx)  # −0 → +0: a zero force gives atan2(0, +0) = 0, as heading_error does
        # eq. 6: the heading error and ω = sign(err) · min(|err| / Δt, w_max, sqrt(2 α |err|))
        err = _arctan2(fy, fx, b.err)
        ae = _absolute(err, b.ae)
        w = _divide(ae, dt, b.w)
        if k_rot is not None:
            lim = _multiply(ae, k_rot, b.lim)
            _sqrt(lim, lim)
            _minimum(lim, w_max, out=lim)
            _minimum(w, lim, out=w)
        else:
            _minimum(w, w_max, out=w)
        _copysign(w, err, w)
        # eq. 7 and the heading slowdown, times Δt: the step of eq. 4
        v = _divide(max_rep, k_f, b.v)
        _add(v, _ONE, v)
        _divide(v_max_dt, v, v)
        if slowdown:
            cos_err = _cos(err, b.lim)
            _maximum(cos_err, _ZERO, out=cos_err)
            _multiply(v, cos_err, v)
        # eq. 4, n steps: p' − p = v Δt · sin(nα/2)/sin(α/2) · e^{j(θ_t + (n−1)α/2)}, α = ωΔt, as x + jy
        z = b.z
        n = self._steps
        if n == 1:
            _multiply(v, self._heading, z)
        else:
            # j(θ_t + (n−1)α/2) in a complex buffer whose real part stays 0
            mid = _multiply(w, mid_dt, b.mid)
            _add(mid, theta, mid)
            half = _multiply(w, half_dt, b.half)
            _multiply(half, n_c, b.snh)
            _sin(b.hs, b.hs)  # in place: sin(α/2), sin(nα/2)
            gain = b.gain
            gain.fill(float(n))
            _divide(b.snh, b.half, gain, where=_not_equal(b.half, _ZERO, b.msk))
            _exp(b.jmid, z)
            _multiply(v, gain, v)
            _multiply(z, v, z)
        # eqs. 16-18
        path = _absolute(_subtract(z, self._goal_c, b.zm), b.path)
        _multiply(path, phi1, path)
        d = _absolute(_subtract(z, self._nearest_c, b.zd), b.dk)
        _maximum(d, _EPS, out=d)
        _divide(phi2, d, d)
        out: FloatArray = _add(path, _add_reduce(d, axis=0, out=b.dist))
        return out


class ParticleSwarm:
    """Global-best PSO over a box, one instance per planner; buffers are reused every cycle."""

    def __init__(self, bounds: PsoBounds, settings: PsoSettings, rng: np.random.Generator) -> None:
        self.bounds = bounds
        self.settings = settings
        self._rng = rng
        self._lo, self._hi = bounds.arrays()
        self._vmax = settings.v_clamp * (self._hi - self._lo)
        n = settings.particles
        self._x = np.empty((n, 5))
        self._v = np.empty((n, 5))
        self._pbest = np.empty((n, 5))
        self._pbest_f = np.empty(n)
        self._r = np.empty((2, n, 5))
        self._diff = np.empty((2, n, 5))  # pbest − x, gbest − x
        self._improved = np.empty(n, dtype=bool)
        self._improved_col = self._improved[:, None]
        self._c12 = np.empty((2, n, 5))
        self._c12[0], self._c12[1] = settings.c1, settings.c2
        self._w = np.full((n, 5), settings.w)
        self._vmax_full = np.broadcast_to(self._vmax, (n, 5)).copy()
        self._nvmax = -self._vmax_full
        self._lo_full = np.broadcast_to(self._lo, (n, 5)).copy()
        self._hi_full = np.broadcast_to(self._hi, (n, 5)).copy()

    def optimize(self, fitness_fn: Fitness, warm_start: FloatArray | None = None) -> PsoResult:
        """Minimize ``fitness_fn`` (maps (P, 5) to (P,)); ``warm_start`` (5,) is seeded as particle 0."""
        s, rng = self.settings, self._rng
        lo, hi, vmax = self._lo, self._hi, self._vmax
        x, v, pbest, pbest_f, r = self._x, self._v, self._pbest, self._pbest_f, self._r
        rng.random(out=x)
        x *= hi - lo
        x += lo
        if warm_start is not None:
            np.clip(warm_start, lo, hi, out=x[0])
        rng.random(out=v)
        v -= 0.5
        v *= vmax
        pbest[:] = x
        pbest_f.fill(np.inf)
        improved, improved_col, diff, c12, w, nvmax = (
            self._improved, self._improved_col, self._diff, self._c12, self._w, self._nvmax
        )
        vmax_full, lo_full, hi_full = self._vmax_full, self._lo_full, self._hi_full
        d_local, d_global = diff
        r_local, r_global = r
        last = s.iterations - 1
        g = 0
        for it in range(s.iterations):
            f = fitness_fn(x)
            _less(f, pbest_f, improved)
            _np_copyto(pbest, x, where=improved_col)
            _np_copyto(pbest_f, f, where=improved)
            g = int(pbest_f.argmin())
            if it == last:
                break
            rng.random(out=r)
            # v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x), then clamp and move (the same operations in the
            # same order as the plain expression; constants pre-broadcast to full shape)
            _multiply(r, c12, r)
            _subtract(pbest, x, d_local)
            _subtract(pbest[g], x, d_global)
            _multiply(r, diff, r)
            _multiply(v, w, v)
            _add(v, r_local, v)
            _add(v, r_global, v)
            _maximum(v, nvmax, out=v)
            _minimum(v, vmax_full, out=v)
            _add(x, v, x)
            _maximum(x, lo_full, out=x)
            _minimum(x, hi_full, out=x)
        return PsoResult(
            best=pbest[g].copy(), fitness=float(pbest_f[g]), evaluations=s.particles * s.iterations
        )
