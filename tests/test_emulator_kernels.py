"""The compiled loops of ``emulator.kernels`` give the numpy expressions' values bit for bit: per-owner signed
distances, ray casts on segments, circles and robot bodies, clearance rows."""

from __future__ import annotations

import math

import numpy as np

from emulator.geometry import (
    Box,
    Circle,
    OwnerDistance,
    Polygon,
    Segment,
    Shape,
    build_geometry,
    ray_circles,
    ray_segments,
)
from emulator.kernels import _fraction, cast_rays, clearance_rows, owner_bounds, static_robot_clearance


def _shapes(rng: np.random.Generator, n: int) -> list[Shape]:
    out: list[Shape] = []
    for k in range(n):
        cx, cy = (float(v) for v in rng.uniform(-6, 6, 2))
        kind = k % 5
        if kind == 0:
            out.append(Circle(cx, cy, float(rng.uniform(0.1, 0.6))))
        elif kind == 1:
            out.append(Box(cx, cy, float(rng.uniform(0.2, 2.0)), float(rng.uniform(0.2, 2.0)),
                           float(rng.uniform(0, math.pi))))
        elif kind == 2:
            angs = np.sort(rng.uniform(0, 2 * math.pi, 5))
            r = rng.uniform(0.3, 1.5, 5)
            out.append(Polygon(tuple((cx + float(a * math.cos(t)), cy + float(a * math.sin(t)))
                                     for a, t in zip(r, angs, strict=True))))
        elif kind == 3:
            out.append(Segment(cx, cy, cx + float(rng.uniform(-2, 2)), cy + float(rng.uniform(-2, 2))))
        else:
            out.append(Segment(cx, cy, cx, cy))  # zero length
    return out


def test_owner_distance_equals_numpy() -> None:
    rng = np.random.default_rng(11)
    shapes = _shapes(rng, 30)
    owners = [int(o) for o in rng.integers(0, 8, len(shapes))]
    od = OwnerDistance(build_geometry(shapes, owners, 9))  # owner 8 has no element
    for n in (1, 7, 500):
        px, py = rng.uniform(-7, 7, n), rng.uniform(-7, 7, n)
        assert np.array_equal(od.per_owner(px, py), od.per_owner_numpy(px, py))
    moved = od.geom.translated(rng.uniform(-1, 1, (9, 2)), seg_item=od.geom.seg_owner, circ_item=od.geom.circ_owner,
                               poly_item=od.geom.poly_owner)
    px, py = rng.uniform(-7, 7, 300), rng.uniform(-7, 7, 300)
    assert np.array_equal(od.per_owner(px, py, moved), od.per_owner_numpy(px, py, moved))


def test_cast_rays_equals_numpy() -> None:
    rng = np.random.default_rng(12)
    g = build_geometry(_shapes(rng, 25))
    more = build_geometry([Circle(1.0, 1.0, 0.4), Box(-2.0, 3.0, 0.5, 0.8, 0.3)])
    per, n_rob = 6, 5
    n = per * n_rob
    ox, oy = rng.uniform(-6, 6, n), rng.uniform(-6, 6, n)
    ang = rng.uniform(-math.pi, math.pi, n)
    dx, dy = np.cos(ang), np.sin(ang)
    bodies = np.stack([rng.uniform(-6, 6, n_rob), rng.uniform(-6, 6, n_rob), np.full(n_rob, 0.25)], axis=1)
    # every segment and circle a candidate of every ray; each robot sees every other robot's body
    seg_count, circ_count = np.full(n, len(g.segs), dtype=np.intp), np.full(n, len(g.circles), dtype=np.intp)
    seg_idx = np.tile(np.arange(len(g.segs), dtype=np.intp), (n, 1))
    circ_idx = np.tile(np.arange(len(g.circles), dtype=np.intp), (n, 1))
    others = [[j for j in range(n_rob) if j != i] for i in range(n_rob)]
    body_start = np.arange(n_rob + 1, dtype=np.intp) * (n_rob - 1)
    dist = np.full(n, np.inf)
    cast_rays(ox, oy, dx, dy, dist, seg_count, seg_idx, g.segs, circ_count, circ_idx, g.circles, more.segs,
              more.circles, per, body_start, np.array([j for o in others for j in o], dtype=np.intp), bodies)
    want = np.minimum(ray_segments(ox, oy, dx, dy, g.segs), ray_circles(ox, oy, dx, dy, g.circles))
    want = np.minimum(want, ray_segments(ox, oy, dx, dy, more.segs))
    want = np.minimum(want, ray_circles(ox, oy, dx, dy, more.circles))
    for r in range(n):
        want[r] = min(want[r], ray_circles(ox[r : r + 1], oy[r : r + 1], dx[r : r + 1], dy[r : r + 1],
                                           bodies[others[r // per]])[0])
    assert np.array_equal(dist, want)


def _rows(static: OwnerDistance, movers: OwnerDistance, px: np.ndarray, py: np.ndarray, rows: np.ndarray,
          rx: np.ndarray, ry: np.ndarray, radius: np.ndarray, want: tuple[bool, bool], lo: np.ndarray,
          keep_below: float) -> np.ndarray:
    out: np.ndarray = clearance_rows(px, py, rows, rx, ry, radius, want[0], want[1], lo, static.arrays(),
                                     movers.arrays(), static.n_owners, movers.n_owners, static.lists(),
                                     movers.lists(), owner_bounds(static.arrays(), static.lists(), static.n_owners),
                                     keep_below)
    return out


def test_clearance_rows_equal_numpy() -> None:
    rng = np.random.default_rng(13)
    static = OwnerDistance(build_geometry(_shapes(rng, 20)))
    movers = OwnerDistance(build_geometry([Circle(0.0, 0.0, 0.3), Box(2.0, 0.0, 0.4, 0.6)]))
    n_rob = 12
    rx, ry = rng.uniform(-6, 6, n_rob), rng.uniform(-6, 6, n_rob)
    radius = rng.uniform(0.2, 0.3, n_rob)
    rows = np.array([0, 3, 4, 11], dtype=np.intp)
    px, py = rx[rows] + 0.01, ry[rows] - 0.02
    got = _rows(static, movers, px, py, rows, rx, ry, radius, (True, True), np.zeros((2, len(rows))), np.inf)
    r = radius[rows][:, None]
    rr = np.hypot(px[:, None] - rx[None, :], py[:, None] - ry[None, :]) - r - radius
    rr[np.arange(len(rows)), rows] = np.inf
    want = np.concatenate([static.per_owner_numpy(px, py) - r, movers.per_owner_numpy(px, py) - r, rr], axis=1)
    assert np.array_equal(got, want)
    lo = rng.uniform(1.0, 2.0, (2, len(rows)))
    part = _rows(static, movers, px, py, rows, rx, ry, radius, (False, True), lo, np.inf)
    assert np.array_equal(part[:, : static.n_owners], np.repeat(lo[0][:, None], static.n_owners, axis=1))
    assert np.array_equal(part[:, static.n_owners :], want[:, static.n_owners :])


def test_pruned_clearance_rows_keep_minima_and_near_entries() -> None:
    """With pruning, every group's smallest entry and every entry up to ``keep_below`` are the true values;
    the others are lower bounds above both."""
    rng = np.random.default_rng(14)
    static = OwnerDistance(build_geometry(_shapes(rng, 40), [k // 2 for k in range(40)], 21))
    movers = OwnerDistance(build_geometry([Circle(0.0, 0.0, 0.3), Box(2.0, 0.0, 0.4, 0.6)]))
    n_rob = 40
    rx, ry = rng.uniform(-7, 7, n_rob), rng.uniform(-7, 7, n_rob)
    radius = np.full(n_rob, 0.25)
    rows = np.arange(n_rob, dtype=np.intp)
    lo = np.zeros((2, n_rob))
    exact = _rows(static, movers, rx, ry, rows, rx, ry, radius, (True, True), lo, np.inf)
    keep = 0.3
    got = _rows(static, movers, rx, ry, rows, rx, ry, radius, (True, True), lo, keep)
    c0, c1 = static.n_owners, static.n_owners + movers.n_owners
    for cols in (slice(0, c0), slice(c0, c1), slice(c1, None)):
        g, e = got[:, cols], exact[:, cols]
        assert np.array_equal(g.min(axis=1), e.min(axis=1))
        bound = g != e
        assert (g[bound] < e[bound]).all()
        assert (g[bound] > keep).all()
        assert (g >= e.min(axis=1)[:, None]).all()
    assert (got != exact).any()  # something was pruned


def test_secant_fraction_equals_numpy() -> None:
    """The secant's trial fraction, including a zero denominator (inf, nan) and out-of-range values."""
    hi = np.array([1.0, 1.0, 0.5, 1.0, 0.3, 1.0, 1.0])
    c0 = np.array([0.01, 0.02, 0.003, 0.0, 0.004, 0.01, 1e-300])
    cs = np.array([-0.01, 0.02, -0.001, 0.0, 0.006, -1e-17, -1e-300])
    shrink = 1.0 - 1e-3
    with np.errstate(divide="ignore", invalid="ignore"):
        want = np.clip(np.nan_to_num(hi * c0 / (c0 - cs)) * shrink, 0.0, 1.0)
    got = np.array([_fraction(h, a, c, shrink) for h, a, c in zip(hi, c0, cs, strict=True)])
    assert np.array_equal(got, want)


def test_static_robot_clearance_is_the_smallest_entry() -> None:
    """The push's clearance (owners and robots skipped by their bounds) is the smallest true entry."""
    rng = np.random.default_rng(15)
    static = OwnerDistance(build_geometry(_shapes(rng, 30)))
    bounds = owner_bounds(static.arrays(), static.lists(), static.n_owners)
    n_rob = 30
    rx, ry = rng.uniform(-7, 7, n_rob), rng.uniform(-7, 7, n_rob)
    radius = np.full(n_rob, 0.25)
    for _ in range(200):
        i = int(rng.integers(n_rob))
        px, py = float(rng.uniform(-7, 7)), float(rng.uniform(-7, 7))
        got = static_robot_clearance(px, py, i, 0.25, static.arrays(), static.n_owners, static.lists(), bounds,
                                     rx, ry, radius)
        rr = np.hypot(px - rx, py - ry) - 0.25 - radius
        rr[i] = np.inf
        want = min(float((static.per_owner_numpy(np.array([px]), np.array([py])) - 0.25).min()), float(rr.min()))
        assert got == want


def test_warm_up_compiled_the_types_of_the_real_calls() -> None:
    """A world compiles its kernels when built (``kernels.warm_up``) with the types its steps and casts use,
    so no step compiles a new specialization."""
    from emulator import kernels
    from emulator.movers import Mover
    from emulator.world import RobotSpec, World

    rng = np.random.default_rng(16)
    robots = [RobotSpec(f"r{k}", start=(float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)), 0.0))
              for k in range(30)]
    movers = [Mover("m", Box(0.0, 0.0, 0.6, 0.6), ((-3.0, 0.0), (3.0, 0.0)), 1.0)]
    w = World(robots, rng, obstacles=[(f"o{k}", s) for k, s in enumerate(_shapes(rng, 10))], movers=movers,
              sonar_noise=0.001)
    for step in range(30):
        if step % 10 == 0:
            for i in range(w.n):
                w.drive.set_vel(i, float(rng.uniform(-0.3, 0.8)))
                w.drive.set_rot_vel(i, float(rng.uniform(-1.0, 1.0)))
        w.step(0.1)
        w.all_sonar_ranges()
        w.sonar_ranges(step % w.n)
    assert sum(w.contact_counts()) > 0
    for name in kernels.__all__:
        fn = getattr(kernels, name)
        if name != "warm_up":
            assert len(fn.signatures) == 1, (name, fn.signatures)
