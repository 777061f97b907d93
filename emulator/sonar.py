"""The Pioneer sonar ring with MobileSim's model (reference §7 "MobileSim sonar model").

Each transducer (pose from ``arcos.params``, robot frame) casts one ray along its axis (Stage's
``projection_type "single"``); the range is measured from the transducer, limited to
``[sonar_min_range, sonar_max_range]`` (0.1-5 m): nothing hit within range -> max range, a hit closer than the
minimum -> the minimum. Optional uniform noise ``U(-noise, +noise)`` m, drawn from the world's generator,
is added to hits. ``rays > 1`` is the cone option: that many rays spread evenly across the 30° beam
(edges included) and the nearest hit is taken, like Stage's "closest" mode without its random drop-outs.

Rays hit static obstacles and map cells, movers, and the bodies of the other robots (circles of their
``radius``), never the robot's own body. All rays of all robots are cast in one vectorized call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from arcos.params import RobotParams
from emulator.geometry import Geometry, ray_circles, ray_segments

__all__ = ["BEAM_WIDTH_RAD", "SonarRing"]

FloatArray = npt.NDArray[np.float64]
BEAM_WIDTH_RAD = math.radians(30.0)


class SonarRing:
    """The sonar rings of N robots (all of the same transducer count)."""

    def __init__(self, params: Sequence[RobotParams], *, rays: int = 1, noise: float = 0.0,
                 rng: np.random.Generator | None = None) -> None:
        if rays < 1:
            raise ValueError("rays must be >= 1")
        if noise < 0.0:
            raise ValueError("noise must be >= 0")
        if noise > 0.0 and rng is None:
            raise ValueError("sonar noise needs a numpy Generator")
        counts = {len(p.sonar_poses) for p in params}
        if len(counts) > 1:
            raise ValueError("all robots must have the same number of transducers")
        self.n_robots = len(params)
        self.n_sonar = counts.pop() if counts else 0
        self.rays = rays
        self.noise = noise
        self.rng = rng
        self.local = np.array([[(s.x, s.y, s.th) for s in p.sonar_poses] for p in params],
                              dtype=np.float64).reshape(self.n_robots, self.n_sonar, 3)
        self.min_range = np.array([p.sonar_min_range for p in params], dtype=np.float64)
        self.max_range = np.array([p.sonar_max_range for p in params], dtype=np.float64)
        self.offsets = (np.linspace(-BEAM_WIDTH_RAD / 2, BEAM_WIDTH_RAD / 2, rays) if rays > 1
                        else np.zeros(1))

    def transducers(self, x: FloatArray, y: FloatArray, th: FloatArray,
                    robots: npt.NDArray[np.intp] | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
        """World poses (n, S) of the transducers of ``robots`` (default all) at poses (x, y, th) (n,)."""
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        local = self.local if robots is None else self.local[robots]
        lx, ly, lth = local[..., 0], local[..., 1], local[..., 2]
        return x[:, None] + c * lx - s * ly, y[:, None] + s * lx + c * ly, th[:, None] + lth

    def ranges(self, x: FloatArray, y: FloatArray, th: FloatArray, geoms: Sequence[Geometry],
               radius: FloatArray, robots: npt.NDArray[np.intp] | None = None) -> FloatArray:
        """Ranges (m), shape (len(robots), S), for the robots selected (default all).

        ``geoms`` are the obstacle sets (static, movers); ``x, y, th, radius`` describe every robot's body
        so that each ray also sees the other robots.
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
        for g in geoms:
            if len(g.segs):
                dist = np.minimum(dist, ray_segments(ox, oy, dx, dy, g.segs))
            if len(g.circles):
                dist = np.minimum(dist, ray_circles(ox, oy, dx, dy, g.circles))
        if self.n_robots > 1:
            bodies = np.stack([x, y, radius], axis=1)
            owner = np.repeat(sel, self.n_sonar * k)
            dist = np.minimum(dist, _ray_bodies(ox, oy, dx, dy, bodies, owner))
        d = dist.reshape(n_sel, self.n_sonar, k).min(axis=2)
        lo = self.min_range[sel][:, None]
        hi = self.max_range[sel][:, None]
        hit = d <= hi
        if self.noise > 0.0 and self.rng is not None:
            d = d + np.where(hit, self.rng.uniform(-self.noise, self.noise, d.shape), 0.0)
        out: FloatArray = np.where(hit, np.clip(d, lo, hi), hi)
        return out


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
