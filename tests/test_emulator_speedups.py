"""The world's speed-ups give the values of the plain computations: culled sonar, per-owner distances with
the inside pre-test, the per-robot broad phase (against checking every robot in every substep)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from emulator.geometry import (
    Box,
    Circle,
    OwnerDistance,
    Polygon,
    Segment,
    Shape,
    build_geometry,
    point_segment_distance,
    points_in_polygons,
)
from emulator.movers import Mover
from emulator.world import RobotSpec, World


def _shapes(rng: np.random.Generator, n: int, size: float = 8.0) -> list[Shape]:
    out: list[Shape] = []
    for k in range(n):
        cx, cy = (float(v) for v in rng.uniform(-size, size, 2))
        kind = k % 4
        if kind == 0:
            out.append(Circle(cx, cy, float(rng.uniform(0.1, 0.6))))
        elif kind == 1:
            w, h = (float(v) for v in rng.uniform(0.2, 3.0, 2))
            out.append(Box(cx, cy, w, h, float(rng.uniform(0, math.pi))))
        elif kind == 2:
            angs = np.sort(rng.uniform(0, 2 * math.pi, 6))
            r = rng.uniform(0.2, 2.0, 6)
            out.append(Polygon(tuple((cx + float(a * math.cos(t)), cy + float(a * math.sin(t)))
                                     for a, t in zip(r, angs, strict=True))))
        else:
            out.append(Segment(cx, cy, cx + float(rng.uniform(-2, 2)), cy + float(rng.uniform(-2, 2))))
    return out


def _reference_per_owner(px: np.ndarray, py: np.ndarray, shapes: list[Shape], owners: list[int],
                         n_owners: int) -> np.ndarray:
    """Per-owner signed distances, one shape at a time (no grouping, no pre-test)."""
    out = np.full((len(px), n_owners), np.inf)
    inside = np.zeros((len(px), n_owners), dtype=bool)
    for shape, o in zip(shapes, owners, strict=True):
        g = build_geometry([shape])
        if len(g.segs):
            d, _, _ = point_segment_distance(px, py, g.segs)
            out[:, o] = np.minimum(out[:, o], d.min(axis=1))
            if len(g.poly_start):
                inside[:, o] |= points_in_polygons(px, py, g)[:, 0]
    out = np.where(inside, -out, out)
    for shape, o in zip(shapes, owners, strict=True):
        if isinstance(shape, Circle):
            dc = np.hypot(px - shape.cx, py - shape.cy) - shape.radius
            out[:, o] = np.minimum(out[:, o], dc)
    return out


def test_owner_distance_matches_shape_by_shape() -> None:
    rng = np.random.default_rng(3)
    for trial in range(5):
        shapes = _shapes(rng, 24)
        owners = [int(o) for o in rng.integers(0, 10, len(shapes))]
        g = build_geometry(shapes, owners, 10)
        px, py = rng.uniform(-9, 9, 400), rng.uniform(-9, 9, 400)
        got = OwnerDistance(g).per_owner(px, py)
        assert np.array_equal(got, _reference_per_owner(px, py, shapes, owners, 10)), trial


def test_culled_sonar_equals_full_cast() -> None:
    rng = np.random.default_rng(5)
    shapes = _shapes(rng, 40)
    movers = [Mover("m1", Circle(0.0, 0.0, 0.3), ((-5.0, 0.0), (5.0, 0.0)), 0.7),
              Mover("m2", Box(0.0, 0.0, 0.4, 0.6), ((0.0, -5.0), (0.0, 5.0)), 0.5)]
    for n, rays in ((3, 1), (30, 1), (4, 5)):
        robots = [RobotSpec(f"r{k}", start=(float(rng.uniform(-8, 8)), float(rng.uniform(-8, 8)),
                                            float(rng.uniform(-math.pi, math.pi)))) for k in range(n)]
        w = World(robots, np.random.default_rng(0), obstacles=[(f"o{k}", s) for k, s in enumerate(shapes)],
                  movers=movers, sonar_rays=rays)
        for step in range(30):
            for i in range(n):
                w.drive.set_vel(i, float(rng.uniform(-0.3, 1.0)))
                w.drive.set_rot_vel(i, float(rng.uniform(-1.5, 1.5)))
            w.step(0.1)
            d = w.drive
            full = w.sonar.ranges(d.x, d.y, d.th, [w.static, *w._mover_geoms()], w.radius)
            assert np.array_equal(w.all_sonar_ranges(), full), (n, step)
            i = int(rng.integers(n))
            assert np.array_equal(w.sonar_ranges(i), full[i])


class _CheckEverySubstep(World):
    """The world with the broad phase off: every robot is checked in every substep."""

    def _substep(self, dt: float) -> None:
        self._budget[:] = -np.inf
        super()._substep(dt)


def _drive_both(robots: list[RobotSpec], kw: dict[str, Any], rng: np.random.Generator, steps: int,
                v_range: tuple[float, float], w_range: tuple[float, float]) -> World:
    """Step a World and a _CheckEverySubstep twin with the same random commands (renewed every second) and
    assert after every 0.1 s step that poses, stall flags, contacts and clearances agree; returns the World."""
    a = World(robots, np.random.default_rng(0), **kw)
    b = _CheckEverySubstep(robots, np.random.default_rng(0), **kw)
    for step in range(steps):
        if step % 10 == 0:
            for i in range(len(robots)):
                v, w_ = float(rng.uniform(*v_range)), float(rng.uniform(*w_range))
                for world in (a, b):
                    world.drive.set_vel(i, v)
                    world.drive.set_rot_vel(i, w_)
        a.step(0.1)
        b.step(0.1)
        assert np.allclose(a.poses(), b.poses(), rtol=0.0, atol=1e-12), step
        assert np.array_equal(a.stalled_flags(), b.stalled_flags()), step
        assert a.contact_counts() == b.contact_counts(), step
        assert np.allclose(a.clearances(), b.clearances(), rtol=0.0, atol=1e-12), step
    assert [(e.t, e.robot_name, e.other_name) for e in a.contact_events] == \
        [(e.t, e.robot_name, e.other_name) for e in b.contact_events]
    return a


def test_broad_phase_changes_nothing() -> None:
    rng = np.random.default_rng(11)
    shapes = _shapes(rng, 30, size=5.0)
    movers = [Mover("m1", Circle(0.0, 0.0, 0.3), ((-4.0, 0.0), (4.0, 0.0)), 0.8),
              Mover("m2", Circle(0.0, 0.0, 0.25), ((0.0, -4.0), (0.0, 4.0)), 0.6, "loop")]
    robots = [RobotSpec(f"r{k}", start=(float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)),
                                        float(rng.uniform(-math.pi, math.pi)))) for k in range(12)]
    kw = {"obstacles": [(f"o{k}", s) for k, s in enumerate(shapes)], "movers": movers}
    a = _drive_both(robots, kw, rng, 60, (-0.3, 1.2), (-0.8, 0.8))
    assert len(a.contact_events) > 5


def test_skipped_columns_change_nothing_when_pressed() -> None:
    """Robots driven into walls, boxes and each other (stalled for many substeps) while movers pass: the
    contact check that leaves the static or mover columns at their lower bounds gives the full check's
    poses, contacts and clearances."""
    walls: list[tuple[str, Shape]] = [("w1", Segment(-3.0, -3.0, 3.0, -3.0)), ("w2", Segment(3.0, -3.0, 3.0, 3.0)),
                                      ("b1", Box(0.0, 1.5, 1.0, 0.4, 0.3)), ("c1", Circle(-1.5, 0.0, 0.3))]
    movers = [Mover("m1", Circle(0.0, 0.0, 0.25), ((-2.5, -1.0), (2.5, -1.0)), 0.4),
              Mover("m2", Box(0.0, 0.0, 0.3, 0.3), ((-1.0, 2.5), (-1.0, -2.5)), 0.5, "loop")]
    starts = [(0.0, -2.2, -1.4), (2.2, 0.0, 0.1), (0.0, 0.8, 1.6), (-0.8, 0.0, 3.1), (0.9, -0.3, 0.0),
              (1.5, -0.3, 3.1)]
    robots = [RobotSpec(f"r{k}", start=s) for k, s in enumerate(starts)]
    kw = {"obstacles": walls, "movers": movers}
    a = _drive_both(robots, kw, np.random.default_rng(2), 80, (0.2, 0.7), (-0.3, 0.3))
    assert sum(a.contact_counts()) >= 4
