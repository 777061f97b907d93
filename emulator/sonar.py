"""The Pioneer sonar ring with MobileSim's model (reference §7 "MobileSim sonar model").

Each transducer (MobileSim's pose, ``RobotParams.emulated_sonar``, robot frame) casts one ray along its axis (Stage's
``projection_type "single"``); the range is measured from the transducer, limited to
``[sonar_min_range, sonar_max_range]`` (0.1-5 m): nothing hit within range -> max range, a hit closer than the
minimum -> the minimum. Optional uniform noise ``U(-noise, +noise)`` m, drawn from the world's generator,
is added to hits. ``rays > 1`` is the cone option: that many rays spread evenly across the 30° beam
(edges included) and the nearest hit is taken, like Stage's "closest" mode without its random drop-outs.

Rays hit static obstacles and map cells, movers, and the bodies of the other robots (circles of their
``radius``), never the robot's own body. All rays of all robots are cast in one vectorized call.

Culling (speed only, same ranges). Nothing farther than the maximum range from a transducer can change a
range (it would read as max range anyway), so each ray is tested only against the static segments and
circles that can lie on its first ``max range`` metres, and against the bodies of the robots near it. A
ray's static candidates are chosen for a neighbourhood of the robot's pose: everything whose bounding
circle comes within ``CULL_MOVE + CULL_TURN * (transducer offset + max range)`` of the ray, enough for any
pose within ``CULL_MOVE`` m and ``CULL_TURN`` rad of it; they are chosen again when the robot has left
that neighbourhood. Each remaining ray-object distance is computed with the same expressions as without
culling, so the ranges are the same.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from arcos.params import RobotParams, SonarPose
from emulator.geometry import Geometry, ray_circles, ray_segments

__all__ = ["BEAM_WIDTH_RAD", "CULL_MOVE", "CULL_TURN", "SonarRing"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
_Pairs = tuple[tuple[npt.NDArray[Any], ...], tuple[npt.NDArray[Any], ...]]
BEAM_WIDTH_RAD = math.radians(30.0)
CULL_MOVE = 0.75  # m a robot may move before its rays' static candidates are chosen again
CULL_TURN = 0.3  # rad a robot may turn before its rays' static candidates are chosen again
_SMALL = 24  # robots: up to this many, every ray is tested against every other robot's body
_CULL_EPS = 1e-6  # m of slack on every culling distance (rounding)


class SonarRing:
    """The sonar rings of N robots (models may differ in their transducer counts: ``counts``)."""

    def __init__(self, params: Sequence[RobotParams], *, rays: int = 1, noise: float = 0.0,
                 rng: np.random.Generator | None = None) -> None:
        if rays < 1:
            raise ValueError("rays must be >= 1")
        if noise < 0.0:
            raise ValueError("noise must be >= 0")
        if noise > 0.0 and rng is None:
            raise ValueError("sonar noise needs a numpy Generator")
        self.counts = tuple(len(p.emulated_sonar) for p in params)  # each robot's own transducer count
        self.n_robots = len(params)
        self.n_sonar = max(self.counts, default=0)
        self.rays = rays
        self.noise = noise
        self.rng = rng
        # a robot with fewer transducers than the largest ring repeats its last one (ranges past its count
        # are cast but never reported)
        self.local = np.array([[(s.x, s.y, s.th) for s in _padded_ring(p.emulated_sonar, self.n_sonar)]
                               for p in params], dtype=np.float64).reshape(self.n_robots, self.n_sonar, 3)
        self.min_range = np.array([p.sonar_min_range for p in params], dtype=np.float64)
        self.max_range = np.array([p.sonar_max_range for p in params], dtype=np.float64)
        self.offsets = (np.linspace(-BEAM_WIDTH_RAD / 2, BEAM_WIDTH_RAD / 2, rays) if rays > 1
                        else np.zeros(1))
        self._static_cache: _RayCandidates | None = None
        self._reach_cache = self._reach()

    def transducers(self, x: FloatArray, y: FloatArray, th: FloatArray,
                    robots: npt.NDArray[np.intp] | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
        """World poses (n, S) of the transducers of ``robots`` (default all) at poses (x, y, th) (n,)."""
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        local = self.local if robots is None else self.local[robots]
        lx, ly, lth = local[..., 0], local[..., 1], local[..., 2]
        return x[:, None] + c * lx - s * ly, y[:, None] + s * lx + c * ly, th[:, None] + lth

    def ranges(self, x: FloatArray, y: FloatArray, th: FloatArray, geoms: Sequence[Geometry],
               radius: FloatArray, robots: npt.NDArray[np.intp] | None = None, *,
               static: Geometry | None = None) -> FloatArray:
        """Ranges (m), shape (len(robots), S), for the robots selected (default all).

        ``geoms`` are the obstacle sets (static, movers); ``x, y, th, radius`` describe every robot's body
        so that each ray also sees the other robots. ``static`` is one more obstacle set that never changes
        (the same object on every call): its candidates are culled per robot neighbourhood (module
        docstring), and the other robots' bodies are culled too.
        """
        sel = np.arange(self.n_robots) if robots is None else np.asarray(robots, dtype=np.intp)
        n_sel = len(sel)
        tx, ty, tth = self.transducers(x[sel], y[sel], th[sel], sel)
        k = len(self.offsets)
        ox = np.repeat(tx.ravel(), k)
        oy = np.repeat(ty.ravel(), k)
        ang = (tth[..., None] + self.offsets).ravel()
        dx, dy = np.cos(ang), np.sin(ang)
        dist = np.full(ox.shape, np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            if static is None:
                for g in geoms:
                    if len(g.segs):
                        dist = np.minimum(dist, ray_segments(ox, oy, dx, dy, g.segs))
                    if len(g.circles):
                        dist = np.minimum(dist, ray_circles(ox, oy, dx, dy, g.circles))
                if self.n_robots > 1:
                    owner = np.repeat(sel, self.n_sonar * k)
                    bodies = np.stack([x, y, radius], axis=1)
                    dist = np.minimum(dist, _ray_bodies(ox, oy, dx, dy, bodies, owner))
            else:
                cache = self._static_cache
                if cache is None or cache.geom is not static:
                    cache = _RayCandidates(static, self)
                    self._static_cache = cache
                dist = cache.cast(dist, x, y, th, sel, robots is None, ox, oy, dx, dy)
                # the moving circles (movers, and the other robots when few) in one pass
                circles = [g.circles for g in geoms if len(g.circles)]
                for g in geoms:
                    if len(g.segs):
                        dist = np.minimum(dist, ray_segments(ox, oy, dx, dy, g.segs))
                n_fixed = sum(len(c) for c in circles)
                few = 1 < self.n_robots <= _SMALL
                if few:
                    circles.append(np.stack([x, y, radius], axis=1))
                if circles:
                    cc = np.concatenate(circles) if len(circles) > 1 else circles[0]
                    mx = ox[:, None] - cc[None, :, 0]
                    my = oy[:, None] - cc[None, :, 1]
                    b = mx * dx[:, None] + my * dy[:, None]
                    c = mx * mx + my * my - cc[None, :, 2] ** 2
                    disc = b * b - c
                    t = -b - np.sqrt(disc)
                    t = np.where(c <= 0.0, 0.0, np.where((disc >= 0.0) & (t >= 0.0), t, np.inf))
                    if few:
                        t[np.arange(len(ox)), n_fixed + np.repeat(sel, self.n_sonar * k)] = np.inf
                    dist = np.minimum(dist, t.min(axis=1))
                if self.n_robots > _SMALL:
                    bodies = np.stack([x, y, radius], axis=1)
                    dist = np.minimum(dist, self._cast_bodies(x, y, sel, bodies, ox, oy, dx, dy).ravel())
        d = dist.reshape(n_sel, self.n_sonar, k).min(axis=2)
        lo = self.min_range[sel][:, None]
        hi = self.max_range[sel][:, None]
        hit = d <= hi
        if self.noise > 0.0 and self.rng is not None:
            d = d + np.where(hit, self.rng.uniform(-self.noise, self.noise, d.shape), 0.0)
        out: FloatArray = np.where(hit, np.clip(d, lo, hi), hi)
        return out

    # -- culling ----------------------------------------------------------------------------------------

    def _reach(self) -> FloatArray:
        """(N,) how far from a robot's centre its rays can see something: max range plus transducer offset."""
        off = np.hypot(self.local[..., 0], self.local[..., 1]).max(axis=1) if self.n_sonar else np.zeros(
            self.n_robots)
        out: FloatArray = self.max_range + off + _CULL_EPS
        return out

    def _cast_bodies(self, x: FloatArray, y: FloatArray, sel: IntArray, bodies: FloatArray, ox: FloatArray,
                     oy: FloatArray, dx: FloatArray, dy: FloatArray) -> FloatArray:
        """(n_sel, rays per robot) nearest hits on the other robots' bodies within reach."""
        reach = self._reach_cache
        cd = np.hypot(x[sel][:, None] - x[None, :], y[sel][:, None] - y[None, :])
        near = cd <= reach[sel][:, None] + bodies[None, :, 2]
        near[np.arange(len(sel)), sel] = False
        idx, valid = _padded(near)
        n_sel = len(sel)
        per = len(ox) // n_sel if n_sel else 0
        if idx.shape[1] == 0:
            return np.full((n_sel, per), np.inf)
        b = bodies[idx]  # (n_sel, K, 3)
        b[~valid] = np.nan
        return _ray_circles_t(ox.reshape(n_sel, per, 1), oy.reshape(n_sel, per, 1), dx.reshape(n_sel, per, 1),
                              dy.reshape(n_sel, per, 1), b[:, None, :, 0], b[:, None, :, 1], b[:, None, :, 2])


def _padded_ring(ring: Sequence[SonarPose], n: int) -> list[SonarPose]:
    """``ring`` extended to ``n`` transducers by repeating its last one (an empty ring by a dummy at the centre)."""
    poses = list(ring) or [SonarPose(0.0, 0.0, 0.0)]
    return poses + [poses[-1]] * (n - len(ring)) if n > len(ring) else poses[:n]


def _padded(mask: npt.NDArray[np.bool_]) -> tuple[IntArray, npt.NDArray[np.bool_]]:
    """Per row, the column indices where ``mask`` is set (ascending), padded to the longest row."""
    k = int(mask.sum(axis=1).max()) if mask.size else 0
    order = np.argsort(~mask, axis=1, kind="stable")[:, :k]
    valid = np.take_along_axis(mask, order, axis=1)
    return order.astype(np.intp), valid


class _RayCandidates:
    """For every ray of every robot, the static segments and circles it can reach from a pose nearby.

    The candidate pairs (ray, element) are kept sorted by ray, with the element constants gathered, so a
    cast is a handful of numpy calls over the pairs only (module docstring).
    """

    def __init__(self, geom: Geometry, ring: SonarRing) -> None:
        self.geom = geom
        segs, circ = geom.segs, geom.circles
        self.n_seg = len(segs)
        self.per = ring.n_sonar * len(ring.offsets)
        n = ring.n_robots
        # bounding circles of the elements: segments (midpoint, half length), then the circles
        mid = (segs[:, :2] + segs[:, 2:]) / 2.0
        half = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]) / 2.0
        self.centre = np.concatenate([mid, circ[:, :2]])
        self.size = np.concatenate([half, circ[:, 2]]) + _CULL_EPS
        # ray_segments' per-segment terms
        ax, ay = segs[:, 0], segs[:, 1]
        self.seg_terms = (ax, ay, segs[:, 2] - ax, segs[:, 3] - ay)
        self.circ_terms = (circ[:, 0], circ[:, 1], circ[:, 2])
        off = np.hypot(ring.local[..., 0], ring.local[..., 1]).max(axis=1) if ring.n_sonar else np.zeros(n)
        self.length = ring.max_range + _CULL_EPS
        self.slack = CULL_MOVE + CULL_TURN * (off + ring.max_range) + _CULL_EPS
        self.pose = np.zeros((n, 3))
        self.valid = np.zeros(n, dtype=bool)
        self.mask_seg = np.zeros((n * self.per, self.n_seg), dtype=bool)
        self.mask_circ = np.zeros((n * self.per, len(circ)), dtype=bool)
        self._all: _Pairs | None = None  # all robots' pairs

    def cast(self, dist: FloatArray, x: FloatArray, y: FloatArray, th: FloatArray, sel: IntArray, all_rows: bool,
             ox: FloatArray, oy: FloatArray, dx: FloatArray, dy: FloatArray) -> FloatArray:
        """``dist`` (rays of ``sel``, robot-major) lowered to the nearest static hits (call it with numpy's
        division and invalid warnings off)."""
        per = self.per
        turn = np.abs(((th[sel] - self.pose[sel, 2]) + np.pi) % (2.0 * np.pi) - np.pi)
        stale = ~self.valid[sel] | (np.hypot(x[sel] - self.pose[sel, 0], y[sel] - self.pose[sel, 1])
                                    > CULL_MOVE) | (turn > CULL_TURN)
        if stale.any():
            li = np.flatnonzero(stale)
            rob = sel[li]
            local = (li[:, None] * per + np.arange(per)).ravel()
            rox, roy, rdx, rdy = ox[local], oy[local], dx[local], dy[local]
            length = np.repeat(self.length[rob], per)[:, None]
            wx = self.centre[None, :, 0] - rox[:, None]
            wy = self.centre[None, :, 1] - roy[:, None]
            along = np.minimum(np.maximum(wx * rdx[:, None] + wy * rdy[:, None], 0.0), length)
            gx, gy = wx - along * rdx[:, None], wy - along * rdy[:, None]
            bound = self.size + np.repeat(self.slack[rob], per)[:, None]  # already with some slack
            near = gx * gx + gy * gy <= bound * bound
            rows = (rob[:, None] * per + np.arange(per)).ravel()
            self.mask_seg[rows] = near[:, : self.n_seg]
            self.mask_circ[rows] = near[:, self.n_seg :]
            self.pose[rob, 0], self.pose[rob, 1], self.pose[rob, 2] = x[rob], y[rob], th[rob]
            self.valid[rob] = True
            self._all = None
        if all_rows:
            if self._all is None:
                self._all = self._pairs(self.mask_seg, self.mask_circ)
            pairs = self._all
        else:
            rows = (sel[:, None] * per + np.arange(per)).ravel()
            pairs = self._pairs(self.mask_seg[rows], self.mask_circ[rows])
        (sr, sstart, srays, ax, ay, ex, ey), (cr, cstart, crays, ccx, ccy, ccr) = pairs
        if len(sr):
            rdx, rdy = dx[sr], dy[sr]
            wx = ax - ox[sr]
            wy = ay - oy[sr]
            denom = rdx * ey - rdy * ex
            inv = 1.0 / denom  # the caller ignores division and invalid warnings
            t = (wx * ey - wy * ex) * inv
            u = (wx * rdy - wy * rdx) * inv
            ok = (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
            t = np.where(ok, t, np.inf)
            dist[srays] = np.minimum(dist[srays], np.minimum.reduceat(t, sstart))
        if len(cr):
            mx = ox[cr] - ccx
            my = oy[cr] - ccy
            b = mx * dx[cr] + my * dy[cr]
            c = mx * mx + my * my - ccr**2
            disc = b * b - c
            t = -b - np.sqrt(disc)
            t = np.where(c <= 0.0, 0.0, np.where((disc >= 0.0) & (t >= 0.0), t, np.inf))
            dist[crays] = np.minimum(dist[crays], np.minimum.reduceat(t, cstart))
        return dist

    def _pairs(self, mask_seg: npt.NDArray[np.bool_], mask_circ: npt.NDArray[np.bool_]
               ) -> _Pairs:
        """The (ray, segment) and (ray, circle) pairs of the masks, sorted by ray: each pair's ray, each ray's
        first pair and the rays that have one, then the element terms gathered per pair."""
        out = []
        for m, cols in ((mask_seg, self.seg_terms), (mask_circ, self.circ_terms)):
            r, e = np.divmod(np.flatnonzero(m), m.shape[1])  # row-major: sorted by ray
            start = np.flatnonzero(np.concatenate(([True], r[1:] != r[:-1]))) if len(r) else r
            out.append((r, start, r[start], *(c[e] for c in cols)))
        return out[0], out[1]


def _ray_circles_t(ox: FloatArray, oy: FloatArray, dx: FloatArray, dy: FloatArray, cx: FloatArray,
                   cy: FloatArray, cr: FloatArray) -> FloatArray:
    """:func:`emulator.geometry.ray_circles` on broadcast arrays (circles on the last axis; NaN: none)."""
    mx = ox - cx
    my = oy - cy
    b = mx * dx + my * dy
    c = mx * mx + my * my - cr**2
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    t = np.where(c <= 0.0, 0.0, np.where((disc >= 0.0) & (t >= 0.0), t, np.inf))
    result: FloatArray = t.min(axis=-1)
    return result


def _ray_bodies(ox: FloatArray, oy: FloatArray, dx: FloatArray, dy: FloatArray, bodies: FloatArray,
                owner: npt.NDArray[np.intp]) -> FloatArray:
    """Nearest hit on the robot bodies, skipping each ray's own robot (owner index)."""
    mx = ox[:, None] - bodies[None, :, 0]
    my = oy[:, None] - bodies[None, :, 1]
    b = mx * dx[:, None] + my * dy[:, None]
    c = mx * mx + my * my - bodies[None, :, 2] ** 2
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    t = np.where(c <= 0.0, 0.0, np.where((disc >= 0.0) & (t >= 0.0), t, np.inf))
    t[np.arange(len(ox)), owner] = np.inf
    result: FloatArray = t.min(axis=1)
    return result
