"""The Pioneer sonar ring with MobileSim's model (its PioneerRobotModels.world.inc, ``pioneerSonar``).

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

import numpy as np
import numpy.typing as npt

from arcos.params import RobotParams, SonarPose
from emulator.geometry import Geometry, ray_circles, ray_segments
from emulator.kernels import cast_rays, fill_lists, near_bodies, near_elements

__all__ = ["BEAM_WIDTH_RAD", "CULL_MOVE", "CULL_TURN", "SonarRing"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
_Lists = tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]  # per ray: candidate count, candidates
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
                dist = self._cast_culled(static, geoms, x, y, th, radius, sel, robots is None, ox, oy, dx, dy,
                                         dist)
        d = dist.reshape(n_sel, self.n_sonar, k).min(axis=2)
        lo = self.min_range[sel][:, None]
        hi = self.max_range[sel][:, None]
        hit = d <= hi
        if self.noise > 0.0 and self.rng is not None:
            d = d + np.where(hit, self.rng.uniform(-self.noise, self.noise, d.shape), 0.0)
        out: FloatArray = np.where(hit, np.clip(d, lo, hi), hi)
        return out

    # -- culling ----------------------------------------------------------------------------------------

    def _cast_culled(self, static: Geometry, geoms: Sequence[Geometry], x: FloatArray, y: FloatArray,
                     th: FloatArray, radius: FloatArray, sel: IntArray, all_rows: bool, ox: FloatArray,
                     oy: FloatArray, dx: FloatArray, dy: FloatArray, dist: FloatArray) -> FloatArray:
        """``dist`` (the rays of ``sel``, robot-major) lowered to the nearest hits: the culled static
        candidates, every mover element and the other robots' bodies (all of them up to ``_SMALL`` robots,
        those within reach beyond), in one compiled pass (``kernels.cast_rays``)."""
        cache = self._static_cache
        if cache is None or cache.geom is not static:
            cache = _RayCandidates(static, self)
            self._static_cache = cache
        (seg_count, seg_idx), (circ_count, circ_idx) = cache.candidates(x, y, th, sel, all_rows, ox, oy, dx, dy)
        more_segs = [g.segs for g in geoms if len(g.segs)]
        more_circ = [g.circles for g in geoms if len(g.circles)]
        body_start, body_idx = self._body_lists(x, y, radius, sel)
        bodies = np.ascontiguousarray(np.stack([x, y, radius], axis=1))
        cast_rays(np.ascontiguousarray(ox), np.ascontiguousarray(oy), np.ascontiguousarray(dx),
                  np.ascontiguousarray(dy), dist, seg_count, seg_idx, static.segs, circ_count, circ_idx,
                  static.circles, _stacked(more_segs, 4), _stacked(more_circ, 3), self.n_sonar * len(self.offsets),
                  body_start, body_idx, bodies)
        return dist

    def _body_lists(self, x: FloatArray, y: FloatArray, radius: FloatArray, sel: IntArray) -> tuple[IntArray,
                                                                                                   IntArray]:
        """Per robot of ``sel``, the other robots whose bodies its rays are tested against (starts, indices):
        every other robot up to ``_SMALL`` robots, beyond that those whose body comes within the robot's reach
        (module docstring; ``kernels.near_bodies``)."""
        if self.n_robots <= 1:
            return np.zeros(len(sel) + 1, dtype=np.intp), np.zeros(0, dtype=np.intp)
        out: tuple[IntArray, IntArray] = near_bodies(x, y, np.ascontiguousarray(sel, dtype=np.intp),
                                                     self._reach_cache, radius, self.n_robots <= _SMALL)
        return out

    def _reach(self) -> FloatArray:
        """(N,) how far from a robot's centre its rays can see something: max range plus transducer offset."""
        off = np.hypot(self.local[..., 0], self.local[..., 1]).max(axis=1) if self.n_sonar else np.zeros(
            self.n_robots)
        out: FloatArray = self.max_range + off + _CULL_EPS
        return out


def _padded_ring(ring: Sequence[SonarPose], n: int) -> list[SonarPose]:
    """``ring`` extended to ``n`` transducers by repeating its last one (an empty ring by a dummy at the centre)."""
    poses = list(ring) or [SonarPose(0.0, 0.0, 0.0)]
    return poses + [poses[-1]] * (n - len(ring)) if n > len(ring) else poses[:n]


def _stacked(arrays: list[FloatArray], cols: int) -> FloatArray:
    """The rows of ``arrays`` in one C-contiguous (n, cols) array."""
    if not arrays:
        return np.zeros((0, cols))
    return np.ascontiguousarray(np.concatenate(arrays) if len(arrays) > 1 else arrays[0])


class _RayCandidates:
    """For every ray of every robot, the static segments and circles it can reach from a pose nearby.

    The candidates are kept per ray as index lists (a count and a padded row of element indices per ray)
    that the compiled cast (``kernels.cast_rays``) walks (module docstring); only the rays of the robots that
    left their neighbourhood are chosen again.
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
        self.centre = np.ascontiguousarray(np.concatenate([mid, circ[:, :2]]))
        self.size = np.concatenate([half, circ[:, 2]]) + _CULL_EPS
        off = np.hypot(ring.local[..., 0], ring.local[..., 1]).max(axis=1) if ring.n_sonar else np.zeros(n)
        self.length = ring.max_range + _CULL_EPS
        self.slack = CULL_MOVE + CULL_TURN * (off + ring.max_range) + _CULL_EPS
        self.pose = np.zeros((n, 3))
        self.valid = np.zeros(n, dtype=bool)
        # per ray: how many candidates and which (the first ``count`` entries of its row), segments, circles
        self.lists = [(np.zeros(n * self.per, dtype=np.intp), np.zeros((n * self.per, 8), dtype=np.intp))
                      for _ in range(2)]

    def candidates(self, x: FloatArray, y: FloatArray, th: FloatArray, sel: IntArray, all_rows: bool,
                   ox: FloatArray, oy: FloatArray, dx: FloatArray, dy: FloatArray) -> tuple[_Lists, _Lists]:
        """The candidate segments and circles of the rays of ``sel`` (robot-major), as (counts, index rows)
        each; a robot that has left the neighbourhood its candidates were chosen for gets them chosen again."""
        per = self.per
        turn = np.abs(((th[sel] - self.pose[sel, 2]) + np.pi) % (2.0 * np.pi) - np.pi)
        stale = ~self.valid[sel] | (np.hypot(x[sel] - self.pose[sel, 0], y[sel] - self.pose[sel, 1])
                                    > CULL_MOVE) | (turn > CULL_TURN)
        if stale.any():
            li = np.flatnonzero(stale)
            rob = sel[li]
            local = (li[:, None] * per + np.arange(per)).ravel()
            near = near_elements(ox[local], oy[local], dx[local], dy[local], np.repeat(self.length[rob], per),
                                 np.repeat(self.slack[rob], per), self.centre, self.size)  # with some slack
            rows = (rob[:, None] * per + np.arange(per)).ravel()
            self._fill(0, np.ascontiguousarray(near[:, : self.n_seg]), rows)
            self._fill(1, np.ascontiguousarray(near[:, self.n_seg :]), rows)
            self.pose[rob, 0], self.pose[rob, 1], self.pose[rob, 2] = x[rob], y[rob], th[rob]
            self.valid[rob] = True
        if all_rows:
            return self.lists[0], self.lists[1]
        rows = (sel[:, None] * per + np.arange(per)).ravel()
        (sc, si), (cc, ci) = self.lists
        return (sc[rows], si[rows]), (cc[rows], ci[rows])

    def _fill(self, kind: int, near: npt.NDArray[np.bool_], rows: IntArray) -> None:
        """Store the candidates ``near`` of the rays ``rows`` (kind 0 segments, 1 circles), widening the lists
        when a ray has more candidates than they hold."""
        count, idx = self.lists[kind]
        while not fill_lists(near, rows, count, idx):
            wider = np.zeros((idx.shape[0], max(2 * idx.shape[1], int(near.sum(axis=1).max()))), dtype=np.intp)
            wider[:, : idx.shape[1]] = idx
            idx = wider
            self.lists[kind] = (count, idx)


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
