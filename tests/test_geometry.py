"""Geometry: shapes to arrays, ray casting and signed distances, with values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from emulator.geometry import (
    Box,
    Circle,
    OwnerDistance,
    Polygon,
    Segment,
    build_geometry,
    point_in_shape,
    ray_cast,
    shape_edges,
    signed_distance,
)


def a(*v: float) -> np.ndarray:
    return np.array(v, dtype=np.float64)


def test_box_corners_rotated() -> None:
    b = Box(1.0, 2.0, 2.0, 1.0, math.radians(90))
    xs = sorted(round(x, 9) for x, _ in b.corners())
    ys = sorted(round(y, 9) for _, y in b.corners())
    assert xs == [0.5, 0.5, 1.5, 1.5]  # width 2 now along y
    assert ys == [1.0, 1.0, 3.0, 3.0]


def test_edges_counts() -> None:
    assert len(shape_edges(Circle(0, 0, 1))) == 0
    assert len(shape_edges(Segment(0, 0, 1, 0))) == 1
    assert len(shape_edges(Box(0, 0, 1, 1))) == 4
    assert len(shape_edges(Polygon(((0, 0), (1, 0), (0, 1))))) == 3


def test_ray_hits_wall_and_circle() -> None:
    g = build_geometry([Segment(2.0, -1.0, 2.0, 1.0), Circle(0.0, 3.0, 0.5)])
    d = ray_cast(a(0.0, 0.0, 0.0, 0.0), a(0.0, 0.0, 0.0, 0.0),
                 a(0.0, math.pi / 2, math.pi, math.atan2(1.0, 2.0)), g)
    assert d[0] == pytest.approx(2.0)
    assert d[1] == pytest.approx(2.5)  # circle surface at y = 3 - 0.5
    assert math.isinf(d[2])  # behind: nothing
    assert d[3] == pytest.approx(math.hypot(2.0, 1.0))  # the wall's end point exactly


def test_ray_from_inside_circle_is_zero() -> None:
    g = build_geometry([Circle(0.0, 0.0, 1.0)])
    assert ray_cast(a(0.2), a(0.0), a(0.0), g)[0] == 0.0


def test_signed_distance_inside_is_negative() -> None:
    g = build_geometry([Box(0.0, 0.0, 2.0, 2.0), Circle(5.0, 0.0, 1.0)])
    d = signed_distance(a(0.0, 0.5, 3.0, 5.0, 1.0), a(0.0, 0.0, 0.0, 0.5, 1.0), g)
    assert d == pytest.approx([-1.0, -0.5, 1.0, -0.5, 0.0])


def test_per_owner_and_owner_distance_agree() -> None:
    shapes = [Circle(0, 0, 1), Segment(3, -1, 3, 1), Polygon(((5, 0), (6, 0), (6, 1))), Circle(0, 5, 1)]
    g = build_geometry(shapes, [0, 1, 2, 0])
    px, py = a(0.0, 2.0, 5.9), a(2.5, 0.0, 0.1)
    per = signed_distance(px, py, g, per_owner=True)
    assert per.shape == (3, 3)
    assert per[0, 0] == pytest.approx(1.5)  # both circles 2.5 away, minus radius 1
    assert per[1, 1] == pytest.approx(1.0)
    assert per[2, 2] == pytest.approx(-0.1)  # inside the triangle, 0.1 above its bottom edge
    assert np.allclose(OwnerDistance(g).per_owner(px, py), per)
    assert np.allclose(per.min(axis=1), signed_distance(px, py, g))


def test_point_in_shape() -> None:
    assert point_in_shape(0.1, 0.1, Box(0, 0, 1, 1, 0.3))
    assert not point_in_shape(2.0, 0.0, Box(0, 0, 1, 1))
    assert point_in_shape(0.2, 0.2, Polygon(((0, 0), (1, 0), (0, 1))))
    assert not point_in_shape(0.8, 0.8, Polygon(((0, 0), (1, 0), (0, 1))))
    assert point_in_shape(0.0, 0.99, Circle(0, 0, 1))


def test_bad_shapes_rejected() -> None:
    with pytest.raises(ValueError):
        Circle(0, 0, 0)
    with pytest.raises(ValueError):
        Box(0, 0, -1, 1)
    with pytest.raises(ValueError):
        Polygon(((0, 0), (1, 1)))
