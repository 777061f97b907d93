"""Plane geometry for the emulated world: shapes, ray casting and clearances (numpy; the per-owner
distances of :class:`OwnerDistance` in a compiled loop, ``emulator.kernels``).

Shapes are frozen dataclasses in world coordinates (metres, radians). For the vectorized queries a set of
shapes is flattened into a :class:`Geometry`: an ``(M, 4)`` array of segments ``x1 y1 x2 y2``, a ``(K, 3)``
array of circles ``cx cy r`` and, for the closed shapes (box, polygon), their edges again so that a point
inside can be detected (signed distances are negative inside a closed shape). Every segment and circle
carries an *owner* index: the shape (or group of shapes, e.g. a whole ``.map``) it came from, so that
clearances and contacts can be reported per object.

All queries broadcast over many points or rays at once (rays x segments, rays x circles, points x
segments), so that the world never loops over robots in Python.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from emulator.kernels import owner_distance

__all__ = [
    "Box",
    "Circle",
    "Geometry",
    "OwnerDistance",
    "Polygon",
    "Segment",
    "Shape",
    "build_geometry",
    "point_in_shape",
    "ray_cast",
    "shape_edges",
    "shape_extent",
    "signed_distance",
    "translate_shape",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


@dataclass(frozen=True, slots=True)
class Circle:
    """A disc: centre (m) and radius (m)."""

    cx: float
    cy: float
    radius: float

    def __post_init__(self) -> None:
        if not self.radius > 0.0:
            raise ValueError(f"circle radius must be > 0, got {self.radius}")


@dataclass(frozen=True, slots=True)
class Box:
    """A rectangle: centre (m), ``width`` along its own x axis, ``height`` along its y, ``angle`` (rad)."""

    cx: float
    cy: float
    width: float
    height: float
    angle: float = 0.0

    def __post_init__(self) -> None:
        if not (self.width > 0.0 and self.height > 0.0):
            raise ValueError(f"box size must be > 0, got {self.width} x {self.height}")

    def corners(self) -> tuple[tuple[float, float], ...]:
        """The four corners, counter-clockwise."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        hw, hh = self.width / 2.0, self.height / 2.0
        local = ((-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh))
        return tuple((self.cx + c * x - s * y, self.cy + s * x + c * y) for x, y in local)


@dataclass(frozen=True, slots=True)
class Polygon:
    """A closed simple polygon given by its vertices (m), either orientation; at least 3 vertices."""

    points: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        if len(self.points) < 3:
            raise ValueError(f"polygon needs at least 3 points, got {len(self.points)}")


@dataclass(frozen=True, slots=True)
class Segment:
    """A thin wall from (x1, y1) to (x2, y2), m."""

    x1: float
    y1: float
    x2: float
    y2: float


Shape = Circle | Box | Polygon | Segment


def translate_shape(shape: Shape, dx: float, dy: float) -> Shape:
    """The same shape moved by (dx, dy)."""
    if isinstance(shape, Circle):
        return Circle(shape.cx + dx, shape.cy + dy, shape.radius)
    if isinstance(shape, Box):
        return Box(shape.cx + dx, shape.cy + dy, shape.width, shape.height, shape.angle)
    if isinstance(shape, Polygon):
        return Polygon(tuple((x + dx, y + dy) for x, y in shape.points))
    return Segment(shape.x1 + dx, shape.y1 + dy, shape.x2 + dx, shape.y2 + dy)


def shape_edges(shape: Shape) -> list[tuple[float, float, float, float]]:
    """The boundary segments of a shape (none for a circle; the closing edge included for polygons)."""
    if isinstance(shape, Circle):
        return []
    if isinstance(shape, Segment):
        return [(shape.x1, shape.y1, shape.x2, shape.y2)]
    pts = shape.corners() if isinstance(shape, Box) else shape.points
    return [(*pts[k], *pts[(k + 1) % len(pts)]) for k in range(len(pts))]


def shape_extent(shape: Shape) -> tuple[float, float, float, float]:
    """Axis-aligned bounds ``(xmin, ymin, xmax, ymax)``."""
    if isinstance(shape, Circle):
        r = shape.radius
        return (shape.cx - r, shape.cy - r, shape.cx + r, shape.cy + r)
    edges = np.array(shape_edges(shape), dtype=np.float64)
    xs = np.concatenate([edges[:, 0], edges[:, 2]])
    ys = np.concatenate([edges[:, 1], edges[:, 3]])
    return (float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max()))


def _empty(cols: int) -> FloatArray:
    return np.zeros((0, cols), dtype=np.float64)


@dataclass(frozen=True, slots=True)
class Geometry:
    """Shapes flattened into arrays for vectorized queries.

    ``segs`` (M, 4) and ``seg_owner`` (M,); ``circles`` (K, 3) and ``circ_owner`` (K,); ``poly_edges``
    (E, 4) the edges of the closed shapes again, grouped contiguously per polygon, with ``poly_start`` (P,)
    the first edge of each polygon and ``poly_owner`` (P,); ``seg_poly`` (M,) is the closed polygon a
    segment bounds (-1 for a free segment). ``n_owners`` is one more than the largest owner.
    """

    segs: FloatArray = field(default_factory=lambda: _empty(4))
    seg_owner: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    circles: FloatArray = field(default_factory=lambda: _empty(3))
    circ_owner: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    poly_edges: FloatArray = field(default_factory=lambda: _empty(4))
    poly_start: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    poly_owner: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    seg_poly: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    n_owners: int = 0

    @property
    def empty(self) -> bool:
        return len(self.segs) == 0 and len(self.circles) == 0

    def translated(self, offsets: FloatArray, *, seg_item: IntArray, circ_item: IntArray,
                   poly_item: IntArray) -> Geometry:
        """A copy with every element moved by ``offsets[item]`` (offsets (n, 2); item maps elements to rows).

        Used for the movers: their shapes are built once around the origin and shifted each step.
        """
        segs, poly_edges = self.segs, self.poly_edges
        if len(segs):
            so = offsets[seg_item]
            segs = segs + np.concatenate([so, so], axis=1)
        if len(poly_edges):
            pe_item = np.repeat(poly_item, np.diff(np.append(self.poly_start, len(self.poly_edges))))
            po = offsets[pe_item]
            poly_edges = poly_edges + np.concatenate([po, po], axis=1)
        circles = self.circles
        if len(circles):
            circles = circles.copy()
            circles[:, :2] += offsets[circ_item]
        return Geometry(segs, self.seg_owner, circles, self.circ_owner, poly_edges, self.poly_start,
                        self.poly_owner, self.seg_poly, self.n_owners)


def build_geometry(shapes: Sequence[Shape], owners: Sequence[int] | None = None,
                   n_owners: int | None = None) -> Geometry:
    """Flatten shapes into a :class:`Geometry`; ``owners[k]`` is shape k's owner (default: k)."""
    own = list(range(len(shapes))) if owners is None else list(owners)
    if len(own) != len(shapes):
        raise ValueError("one owner per shape")
    segs: list[tuple[float, float, float, float]] = []
    seg_owner: list[int] = []
    circles: list[tuple[float, float, float]] = []
    circ_owner: list[int] = []
    poly_edges: list[tuple[float, float, float, float]] = []
    poly_start: list[int] = []
    poly_owner: list[int] = []
    seg_poly: list[int] = []
    for shape, o in zip(shapes, own, strict=True):
        if isinstance(shape, Circle):
            circles.append((shape.cx, shape.cy, shape.radius))
            circ_owner.append(o)
            continue
        edges = shape_edges(shape)
        segs.extend(edges)
        seg_owner.extend([o] * len(edges))
        seg_poly.extend([-1 if isinstance(shape, Segment) else len(poly_start)] * len(edges))
        if not isinstance(shape, Segment):
            poly_start.append(len(poly_edges))
            poly_edges.extend(edges)
            poly_owner.append(o)
    n = (max(own) + 1 if own else 0) if n_owners is None else n_owners
    return Geometry(
        np.array(segs, dtype=np.float64).reshape(-1, 4),
        np.array(seg_owner, dtype=np.intp),
        np.array(circles, dtype=np.float64).reshape(-1, 3),
        np.array(circ_owner, dtype=np.intp),
        np.array(poly_edges, dtype=np.float64).reshape(-1, 4),
        np.array(poly_start, dtype=np.intp),
        np.array(poly_owner, dtype=np.intp),
        np.array(seg_poly, dtype=np.intp),
        n,
    )


# ---------------------------------------------------------------------------------------------------------
# Ray casting
# ---------------------------------------------------------------------------------------------------------


def ray_segments(ox: FloatArray, oy: FloatArray, dx: FloatArray, dy: FloatArray,
                 segs: FloatArray) -> FloatArray:
    """Distance along each ray (unit direction) to the nearest segment, ``inf`` if none; rays x segments."""
    if len(segs) == 0:
        return np.full(ox.shape, np.inf)
    ax, ay = segs[:, 0], segs[:, 1]
    ex, ey = segs[:, 2] - ax, segs[:, 3] - ay
    # o + t d = a + u e  ->  t = cross(a - o, e) / cross(d, e), u = cross(a - o, d) / cross(d, e)
    wx = ax[None, :] - ox[:, None]
    wy = ay[None, :] - oy[:, None]
    dxc, dyc = dx[:, None], dy[:, None]
    denom = dxc * ey[None, :] - dyc * ex[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / denom
        t = (wx * ey[None, :] - wy * ex[None, :]) * inv
        u = (wx * dyc - wy * dxc) * inv
    ok = (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    t = np.where(ok, t, np.inf)
    result: FloatArray = t.min(axis=1)
    return result


def ray_circles(ox: FloatArray, oy: FloatArray, dx: FloatArray, dy: FloatArray,
                circles: FloatArray) -> FloatArray:
    """Distance along each ray (unit direction) to the nearest circle, ``inf`` if none, 0 from inside."""
    if len(circles) == 0:
        return np.full(ox.shape, np.inf)
    mx = ox[:, None] - circles[None, :, 0]
    my = oy[:, None] - circles[None, :, 1]
    b = mx * dx[:, None] + my * dy[:, None]
    c = mx * mx + my * my - circles[None, :, 2] ** 2
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    t = np.where(c <= 0.0, 0.0, np.where((disc >= 0.0) & (t >= 0.0), t, np.inf))
    result: FloatArray = t.min(axis=1)
    return result


def ray_cast(ox: FloatArray, oy: FloatArray, angle: FloatArray, geom: Geometry) -> FloatArray:
    """Distance from each ray origin along ``angle`` (rad) to the nearest segment or circle (or ``inf``)."""
    dx, dy = np.cos(angle), np.sin(angle)
    return np.minimum(ray_segments(ox, oy, dx, dy, geom.segs), ray_circles(ox, oy, dx, dy, geom.circles))


# ---------------------------------------------------------------------------------------------------------
# Distances
# ---------------------------------------------------------------------------------------------------------


def point_segment_distance(px: FloatArray, py: FloatArray, segs: FloatArray
                           ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Distances (N, M) from points to segments and the nearest points' coordinates (N, M) each."""
    ax, ay = segs[None, :, 0], segs[None, :, 1]
    ex, ey = segs[None, :, 2] - ax, segs[None, :, 3] - ay
    ll = ex * ex + ey * ey
    with np.errstate(divide="ignore", invalid="ignore"):
        u = ((px[:, None] - ax) * ex + (py[:, None] - ay) * ey) / ll
    u = np.clip(np.nan_to_num(u, nan=0.0), 0.0, 1.0)
    qx = ax + u * ex
    qy = ay + u * ey
    d = np.hypot(px[:, None] - qx, py[:, None] - qy)
    return d, qx, qy


def points_in_polygons(px: FloatArray, py: FloatArray, geom: Geometry) -> npt.NDArray[np.bool_]:
    """(N, P): is point n inside closed polygon p (crossing-number test)."""
    n_poly = len(geom.poly_start)
    if n_poly == 0:
        return np.zeros((len(px), 0), dtype=bool)
    e = geom.poly_edges
    y1, y2 = e[None, :, 1], e[None, :, 3]
    x1, x2 = e[None, :, 0], e[None, :, 2]
    pyc = py[:, None]
    straddle = (y1 > pyc) != (y2 > pyc)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = x1 + (pyc - y1) * (x2 - x1) / (y2 - y1)
    cross = straddle & (px[:, None] < xi)
    counts = np.add.reduceat(cross.astype(np.intp), geom.poly_start, axis=1)
    inside: npt.NDArray[np.bool_] = (counts % 2) == 1
    return inside


def signed_distance(px: FloatArray, py: FloatArray, geom: Geometry, *, per_owner: bool = False
                    ) -> FloatArray:
    """Signed distance from points to the geometry's surfaces (negative inside a circle or closed shape).

    Returns (N,) the minimum over everything, or (N, n_owners) the minimum per owner (``inf`` where an
    owner has no element) when ``per_owner``. Inside a closed shape the value is minus the distance to the
    nearest boundary of that shape's owner. Subtract a radius to get a circle's clearance.
    """
    per = OwnerDistance(geom).per_owner(px, py)
    if per_owner:
        return per
    if per.shape[1] == 0:
        return np.full(len(px), np.inf)
    out: FloatArray = per.min(axis=1)
    return out


def point_in_shape(x: float, y: float, shape: Shape) -> bool:
    """Is the point inside (or on) a circle or closed shape; on a segment within 1e-9 m."""
    g = build_geometry([shape])
    return bool(signed_distance(np.array([x]), np.array([y]), g)[0] <= 1e-9)


class OwnerDistance:
    """Per-owner signed distances for one geometry layout, with the grouping work done once.

    ``per_owner(px, py)`` equals ``signed_distance(px, py, geom, per_owner=True)``; a translated copy of the
    same geometry (same owners, e.g. the movers at a later time) may be passed as ``geom``.

    For the geometry given at construction the per-element constants (segment directions, polygon edge
    slopes) are computed once, with the same expressions as :func:`point_segment_distance` and
    :func:`points_in_polygons`, so the values are the same. The crossing-number test is skipped when no
    point can be inside a polygon: a point inside a polygon is within half the polygon's smaller bounding
    box side of one of its edges.
    """

    def __init__(self, geom: Geometry) -> None:
        self.geom = geom
        self.n_owners = geom.n_owners
        self._seg = _grouping(geom.seg_owner)
        self._circ = _grouping(geom.circ_owner)
        self._poly = _grouping(geom.poly_owner)
        self._pre = _SegmentConstants(geom)
        self._lists = (*_by_owner(geom.seg_owner, self.n_owners), *_by_owner(geom.circ_owner, self.n_owners),
                       *_by_owner(geom.poly_owner, self.n_owners))
        # the half bounding-box side of each segment's polygon (-1 for a free segment): the inside pre-test
        if len(geom.poly_start):
            e = geom.poly_edges
            stops = np.append(geom.poly_start[1:], len(e))
            half = np.array([min(np.ptp(e[a:b, [0, 2]]), np.ptp(e[a:b, [1, 3]])) / 2.0
                             for a, b in zip(geom.poly_start, stops, strict=True)])
            self._seg_reach = np.where(geom.seg_poly >= 0, half[np.maximum(geom.seg_poly, 0)] * (1.0 + 1e-9)
                                       + 1e-9, -1.0)
        else:
            self._seg_reach = np.full(len(geom.segs), -1.0)

    def per_owner(self, px: FloatArray, py: FloatArray, geom: Geometry | None = None) -> FloatArray:
        """(N, n_owners) signed distances of the points to each owner (compiled: ``kernels.owner_distance``)."""
        g = self.geom if geom is None else geom
        out: FloatArray = owner_distance(np.ascontiguousarray(px, dtype=np.float64),
                                         np.ascontiguousarray(py, dtype=np.float64), g.segs, g.seg_owner,
                                         self._seg_reach, g.poly_edges, g.poly_start, g.poly_owner, g.circles,
                                         g.circ_owner, self.n_owners)
        return out

    def arrays(self, geom: Geometry | None = None) -> tuple[Any, ...]:
        """The geometry's arrays (default the construction geometry; or a translated copy of it) as
        :func:`kernels.owner_distance` takes them after the points, without the owner count."""
        g = self.geom if geom is None else geom
        return (g.segs, g.seg_owner, self._seg_reach, g.poly_edges, g.poly_start, g.poly_owner, g.circles,
                g.circ_owner)

    def lists(self) -> tuple[Any, ...]:
        """Each owner's segments, circles and closed polygons (ascending), as row starts and indices each:
        what ``kernels.clearance_rows`` takes to compute one owner at a time."""
        return self._lists

    def per_owner_numpy(self, px: FloatArray, py: FloatArray, geom: Geometry | None = None) -> FloatArray:
        """:meth:`per_owner` in numpy array operations (the reference the compiled loop is tested against)."""
        g = self.geom if geom is None else geom
        out = np.full((len(px), self.n_owners), np.inf)
        if len(g.segs):
            pre = self._pre if geom is None or geom is self.geom else _SegmentConstants(g)
            d = pre.distance(px, py)
            _reduce_into(out, d, self._seg)
            if len(g.poly_start) and bool((d <= self._seg_reach[None, :]).any()):
                inside = pre.inside(px, py, g)
                if inside.any():
                    order, starts, cols, identity = self._poly
                    ins = np.logical_or.reduceat(inside if identity else inside[:, order], starts, axis=1)
                    neg = np.zeros(out.shape, dtype=bool)
                    neg[:, cols] = ins
                    out = np.where(neg, -out, out)
        if len(g.circles):
            dc = np.hypot(px[:, None] - g.circles[None, :, 0], py[:, None] - g.circles[None, :, 1])
            _reduce_into(out, dc - g.circles[None, :, 2], self._circ)
        return out


class _SegmentConstants:
    """The per-segment and per-edge terms of :func:`point_segment_distance` and :func:`points_in_polygons`."""

    def __init__(self, g: Geometry) -> None:
        segs = g.segs
        self.ax, self.ay = segs[None, :, 0], segs[None, :, 1]
        self.ex, self.ey = segs[None, :, 2] - self.ax, segs[None, :, 3] - self.ay
        self.ll = self.ex * self.ex + self.ey * self.ey
        self.degenerate = bool((self.ll == 0.0).any())
        e = g.poly_edges
        self.x1, self.y1, self.y2 = e[None, :, 0], e[None, :, 1], e[None, :, 3]
        self.dxe, self.dye = e[None, :, 2] - self.x1, self.y2 - self.y1

    def distance(self, px: FloatArray, py: FloatArray) -> FloatArray:
        """:func:`point_segment_distance`'s distances (N, M)."""
        ax, ay, ex, ey = self.ax, self.ay, self.ex, self.ey
        if self.degenerate:
            with np.errstate(divide="ignore", invalid="ignore"):
                u = ((px[:, None] - ax) * ex + (py[:, None] - ay) * ey) / self.ll
            u = np.nan_to_num(u, nan=0.0)
        else:
            u = ((px[:, None] - ax) * ex + (py[:, None] - ay) * ey) / self.ll
        u = np.minimum(np.maximum(u, 0.0), 1.0)
        d: FloatArray = np.hypot(px[:, None] - (ax + u * ex), py[:, None] - (ay + u * ey))
        return d

    def inside(self, px: FloatArray, py: FloatArray, g: Geometry) -> npt.NDArray[np.bool_]:
        """:func:`points_in_polygons` (N, P)."""
        pyc = py[:, None]
        straddle = (self.y1 > pyc) != (self.y2 > pyc)
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = self.x1 + (pyc - self.y1) * self.dxe / self.dye
        cross = straddle & (px[:, None] < xi)
        counts = np.add.reduceat(cross.astype(np.intp), g.poly_start, axis=1)
        inside: npt.NDArray[np.bool_] = (counts % 2) == 1
        return inside


def _by_owner(owner: IntArray, n_owners: int) -> tuple[IntArray, IntArray]:
    """The elements of each owner (ascending) as row starts (n_owners + 1,) and element indices."""
    order = np.argsort(owner, kind="stable").astype(np.intp)
    start = np.zeros(n_owners + 1, dtype=np.intp)
    np.cumsum(np.bincount(owner, minlength=n_owners)[:n_owners], out=start[1:])
    return start, order


def _grouping(owner: IntArray) -> tuple[IntArray, IntArray, IntArray, bool]:
    order = np.argsort(owner, kind="stable")
    so = owner[order]
    starts = np.flatnonzero(np.r_[True, so[1:] != so[:-1]]) if len(so) else np.zeros(0, dtype=np.intp)
    identity = bool(np.array_equal(order, np.arange(len(owner))))
    return order, starts, so[starts] if len(so) else np.zeros(0, dtype=np.intp), identity


def _reduce_into(out: FloatArray, d: FloatArray, grouping: tuple[IntArray, IntArray, IntArray, bool]) -> None:
    order, starts, cols, identity = grouping
    if len(order) == 0:
        return
    mins = np.minimum.reduceat(d if identity else d[:, order], starts, axis=1)
    out[:, cols] = np.minimum(out[:, cols], mins)
