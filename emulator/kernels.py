"""Compiled loops (numba) of the world's clearance queries and the sonar's ray casts.

Each function computes, element by element, what a vectorized numpy composition of ``emulator.geometry``
states over whole arrays, so the world does not pay numpy's per-call overhead for the many small arrays of
a physics substep. No ``fastmath`` and no fused multiply-add: every operation is the IEEE operation numpy
does, in the same order, and ``hypot`` and ``sqrt`` are libm's and the CPU's as in numpy, so the values are
the same bit for bit (minima are exact in any order). tests/test_emulator_kernels.py compares them with the
numpy expressions.

* :func:`owner_distance`: :func:`emulator.geometry.signed_distance` per owner (point-segment distances,
  the crossing-number inside test of the closed shapes, point-circle distances);
* :func:`cast_rays`: the nearest hit of each ray on candidate segments and circles given per ray
  (:func:`emulator.geometry.ray_segments`, :func:`emulator.geometry.ray_circles`), and on robot bodies
  (circles skipping the ray's own robot).

The first call of each function compiles it (seconds); ``cache=True`` stores the machine code in
``__pycache__`` so later processes load it. Where no cache directory is writable the functions are compiled
without a cache in every process.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from numerics.jit import jit

__all__ = [
    "cast_rays", "clearance_rows", "fill_lists", "near_bodies", "near_elements", "owner_bounds", "owner_distance",
    "push_out", "robot_rows", "secant_cut", "static_robot_clearance", "track_rows", "warm_up",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


@jit
def _segment_distance(px: float, py: float, s: FloatArray) -> float:
    """Distance from (px, py) to segment ``s`` = (x1, y1, x2, y2): ``point_segment_distance``'s expressions
    (a zero-length segment projects to its first point, as its ``nan_to_num`` does)."""
    ax, ay = s[0], s[1]
    ex, ey = s[2] - ax, s[3] - ay
    ll = ex * ex + ey * ey
    u = 0.0 if ll == 0.0 else ((px - ax) * ex + (py - ay) * ey) / ll
    if u < 0.0:
        u = 0.0
    if u > 1.0:
        u = 1.0
    return math.hypot(px - (ax + u * ex), py - (ay + u * ey))


@jit
def _inside(px: float, py: float, edges: FloatArray, a: int, b: int) -> bool:
    """Crossing-number test of the closed polygon ``edges[a:b]`` (``points_in_polygons``' expressions)."""
    crossings = 0
    for k in range(a, b):
        x1, y1, y2 = edges[k, 0], edges[k, 1], edges[k, 3]
        if (y1 > py) != (y2 > py):  # straddles: y2 != y1
            xi = x1 + (py - y1) * (edges[k, 2] - x1) / (y2 - y1)
            if px < xi:
                crossings += 1
    return crossings % 2 == 1


@jit
def owner_distance(px: FloatArray, py: FloatArray, segs: FloatArray, seg_owner: IntArray, seg_reach: FloatArray,
                   poly_edges: FloatArray, poly_start: IntArray, poly_owner: IntArray, circles: FloatArray,
                   circ_owner: IntArray, n_owners: int) -> FloatArray:
    """(N, n_owners) signed distances per owner, ``OwnerDistance.per_owner``: per owner the smallest
    segment distance, negated when the point is inside one of the owner's closed shapes, then the smaller
    with its circles' ``hypot - r``; ``inf`` for an owner with no element. The inside test runs only for a
    point within ``seg_reach`` of some edge of a closed shape (a point inside a polygon is within half its
    bounding box's smaller side of an edge; ``seg_reach`` is -1 for a free segment)."""
    n = px.shape[0]
    out = np.full((n, n_owners), np.inf)
    n_poly = poly_start.shape[0]
    neg = np.zeros(n_owners, dtype=np.bool_)
    for i in range(n):
        x, y = px[i], py[i]
        row = out[i]
        near = False
        for j in range(segs.shape[0]):
            d = _segment_distance(x, y, segs[j])
            o = seg_owner[j]
            if d < row[o]:
                row[o] = d
            if d <= seg_reach[j]:
                near = True
        if near:
            neg[:] = False
            for p in range(n_poly):
                b = poly_start[p + 1] if p + 1 < n_poly else poly_edges.shape[0]
                if _inside(x, y, poly_edges, poly_start[p], b):
                    neg[poly_owner[p]] = True
            for o in range(n_owners):
                if neg[o]:
                    row[o] = -row[o]
        for j in range(circles.shape[0]):
            d = math.hypot(x - circles[j, 0], y - circles[j, 1]) - circles[j, 2]
            o = circ_owner[j]
            if d < row[o]:
                row[o] = d
    return out


@jit
def _hit_segment(ox: float, oy: float, dx: float, dy: float, s: FloatArray) -> float:
    """Distance along the ray to segment ``s`` or ``inf`` (``ray_segments``' expressions)."""
    ax, ay = s[0], s[1]
    ex, ey = s[2] - ax, s[3] - ay
    wx, wy = ax - ox, ay - oy
    denom = dx * ey - dy * ex
    if denom == 0.0:  # numpy: inv = inf, t and u inf or nan, never a hit
        return np.inf
    inv = 1.0 / denom
    t: float = (wx * ey - wy * ex) * inv
    u = (wx * dy - wy * dx) * inv
    if t >= 0.0 and u >= 0.0 and u <= 1.0:
        return t
    return np.inf


@jit
def _hit_circle(ox: float, oy: float, dx: float, dy: float, cx: float, cy: float, r: float) -> float:
    """Distance along the ray to the circle, 0 from inside, or ``inf`` (``ray_circles``' expressions)."""
    mx, my = ox - cx, oy - cy
    b = mx * dx + my * dy
    c = mx * mx + my * my - r * r
    if c <= 0.0:
        return 0.0
    disc = b * b - c
    if disc >= 0.0:
        t = -b - math.sqrt(disc)
        if t >= 0.0:
            return t
    return np.inf


@jit
def cast_rays(ox: FloatArray, oy: FloatArray, dx: FloatArray, dy: FloatArray, dist: FloatArray,
              seg_count: IntArray, seg_idx: IntArray, segs: FloatArray, circ_count: IntArray, circ_idx: IntArray,
              circles: FloatArray, more_segs: FloatArray, more_circles: FloatArray, per: int,
              body_start: IntArray, body_idx: IntArray, bodies: FloatArray) -> None:
    """Lower ``dist`` (one entry per ray) to each ray's nearest hit on: its candidate segments
    ``segs[seg_idx[r, :seg_count[r]]]`` and circles (same layout), every segment of ``more_segs`` and circle of
    ``more_circles``, and the bodies ``bodies[body_idx[body_start[q]:body_start[q + 1]]]`` (circles) listed
    for its robot ``q = r // per`` (the robot's own body is not listed)."""
    for r in range(ox.shape[0]):
        x, y, ux, uy = ox[r], oy[r], dx[r], dy[r]
        best = dist[r]
        for k in range(seg_count[r]):
            t = _hit_segment(x, y, ux, uy, segs[seg_idx[r, k]])
            if t < best:
                best = t
        for k in range(circ_count[r]):
            c = circles[circ_idx[r, k]]
            t = _hit_circle(x, y, ux, uy, c[0], c[1], c[2])
            if t < best:
                best = t
        for k in range(more_segs.shape[0]):
            t = _hit_segment(x, y, ux, uy, more_segs[k])
            if t < best:
                best = t
        for k in range(more_circles.shape[0]):
            t = _hit_circle(x, y, ux, uy, more_circles[k, 0], more_circles[k, 1], more_circles[k, 2])
            if t < best:
                best = t
        robot = r // per
        for k in range(body_start[robot], body_start[robot + 1]):
            c = bodies[body_idx[k]]
            t = _hit_circle(x, y, ux, uy, c[0], c[1], c[2])
            if t < best:
                best = t
        dist[r] = best


@jit
def near_elements(ox: FloatArray, oy: FloatArray, dx: FloatArray, dy: FloatArray, length: FloatArray,
                  slack: FloatArray, centre: FloatArray, size: FloatArray) -> npt.NDArray[np.bool_]:
    """(rays, elements): does element e's bounding circle (``centre[e]``, ``size[e]``) come within
    ``slack[r]`` of ray r's first ``length[r]`` metres (the sonar's culling test, same expressions)."""
    n, m = ox.shape[0], centre.shape[0]
    out = np.empty((n, m), dtype=np.bool_)
    for r in range(n):
        for e in range(m):
            wx = centre[e, 0] - ox[r]
            wy = centre[e, 1] - oy[r]
            along = min(max(wx * dx[r] + wy * dy[r], 0.0), length[r])
            gx, gy = wx - along * dx[r], wy - along * dy[r]
            bound = size[e] + slack[r]
            out[r, e] = gx * gx + gy * gy <= bound * bound
    return out


@jit
def fill_lists(near: npt.NDArray[np.bool_], rows: IntArray, count: IntArray, idx: IntArray) -> bool:
    """Write the set columns of ``near[m]`` (ascending) into ``idx[rows[m]]`` and their number into
    ``count[rows[m]]``; False (nothing written past the width) when a row has more than ``idx``'s width."""
    width = idx.shape[1]
    for m in range(near.shape[0]):
        r = rows[m]
        c = 0
        for j in range(near.shape[1]):
            if near[m, j]:
                if c == width:
                    return False
                idx[r, c] = j
                c += 1
        count[r] = c
    return True


@jit
def near_bodies(x: FloatArray, y: FloatArray, sel: IntArray, reach: FloatArray, radius: FloatArray,
                everyone: bool) -> tuple[IntArray, IntArray]:
    """Per robot of ``sel``, the other robots whose body comes within its ``reach`` (every other robot when
    ``everyone``), as row starts and indices (ascending). The test is on squared distances with 1e-6 m to
    spare, so it keeps every body that ``hypot(...) <= reach + radius`` keeps."""
    n_sel, n = sel.shape[0], x.shape[0]
    start = np.zeros(n_sel + 1, dtype=np.intp)
    idx = np.empty(n_sel * max(n - 1, 0), dtype=np.intp)
    c = 0
    for m in range(n_sel):
        i = sel[m]
        for j in range(n):
            if j == i:
                continue
            if not everyone:
                ux, uy = x[i] - x[j], y[i] - y[j]
                lim = reach[i] + radius[j] + 1e-6
                if ux * ux + uy * uy > lim * lim:
                    continue
            idx[c] = j
            c += 1
        start[m + 1] = c
    return start, idx[:c]


@jit
def _owner_lower_bounds(x: float, y: float, r: float, bx: FloatArray, by: FloatArray, br: FloatArray,
                        lb: FloatArray) -> int:
    """Each owner's lower bound on the clearance of a disc of radius ``r`` at (x, y) (its bounding circle,
    ``owner_bounds``) into ``lb``; returns the owner with the smallest."""
    first = 0
    for o in range(lb.shape[0]):
        ux, uy = x - bx[o], y - by[o]
        lb[o] = math.sqrt(ux * ux + uy * uy) - br[o] - r
        if lb[o] < lb[first]:
            first = o
    return first


@jit
def static_robot_clearance(px: float, py: float, i: int, r_i: float, static: tuple[Any, ...], n_owners: int,
                           lists: tuple[Any, ...], bounds: tuple[Any, ...], rx: FloatArray, ry: FloatArray,
                           radius: FloatArray) -> float:
    """Clearance of robot ``i`` (radius ``r_i``) placed at (px, py) to the static owners and to the other
    robots at (rx, ry): the smallest of ``owner_distance - r_i`` and ``hypot - r_i - radius[j]`` over
    robots ``j != i``, as ``World._distances`` computes each entry (``inf`` when there is nothing); ``static``
    is :func:`owner_distance`'s geometry arguments, ``lists`` and ``bounds`` its owners' elements and
    :func:`owner_bounds`. An owner or robot whose lower bound is not below the smallest value so far is
    skipped (it cannot be the smallest)."""
    best = np.inf
    if n_owners:
        bx, by, br = bounds
        lb = np.empty(n_owners)
        first = _owner_lower_bounds(px, py, r_i, bx, by, br, lb)
        best = _owner_value(px, py, first, static, lists) - r_i
        for o in range(n_owners):
            if o != first and lb[o] < best:
                v = _owner_value(px, py, o, static, lists) - r_i
                if v < best:
                    best = v
    for j in range(rx.shape[0]):
        if j != i and max(abs(px - rx[j]), abs(py - ry[j])) - r_i - radius[j] < best:
            v = math.hypot(px - rx[j], py - ry[j]) - r_i - radius[j]
            if v < best:
                best = v
    return best


@jit
def _owner_columns(out: FloatArray, c0: int, px: FloatArray, py: FloatArray, rows: IntArray, radius: FloatArray,
                   want: bool, lo: FloatArray, geom: tuple[Any, ...], n_owners: int) -> None:
    """Columns ``c0 : c0 + n_owners`` of :func:`clearance_rows`: one geometry's owners."""
    if n_owners == 0:
        return
    if not want:
        for k in range(px.shape[0]):
            out[k, c0 : c0 + n_owners] = lo[k]
        return
    segs, seg_owner, reach, pe, ps, po, circles, circ_owner = geom
    d = owner_distance(px, py, segs, seg_owner, reach, pe, ps, po, circles, circ_owner, n_owners)
    for k in range(px.shape[0]):
        r_k = radius[rows[k]]
        for o in range(n_owners):
            out[k, c0 + o] = d[k, o] - r_k


@jit
def owner_bounds(geom: tuple[Any, ...], lists: tuple[Any, ...], n_owners: int
                  ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per owner a circle (centre x, y and radius) around all of its segments and circles, enlarged by a
    relative 1e-9 and 1e-6 m so that ``sqrt(|p - centre|^2) - radius`` is below the distance from p to any
    of its elements despite rounding; radius ``-inf`` for an owner with no element (distance ``inf``)."""
    segs, circles = geom[0], geom[6]
    seg_os, seg_oi, circ_os, circ_oi = lists[0], lists[1], lists[2], lists[3]
    bx, by, br = np.zeros(n_owners), np.zeros(n_owners), np.full(n_owners, -np.inf)
    for o in range(n_owners):
        lo_x, lo_y, hi_x, hi_y = np.inf, np.inf, -np.inf, -np.inf
        for k in range(seg_os[o], seg_os[o + 1]):
            s = segs[seg_oi[k]]
            lo_x, hi_x = min(lo_x, s[0], s[2]), max(hi_x, s[0], s[2])
            lo_y, hi_y = min(lo_y, s[1], s[3]), max(hi_y, s[1], s[3])
        for k in range(circ_os[o], circ_os[o + 1]):
            c = circles[circ_oi[k]]
            lo_x, hi_x = min(lo_x, c[0] - c[2]), max(hi_x, c[0] + c[2])
            lo_y, hi_y = min(lo_y, c[1] - c[2]), max(hi_y, c[1] + c[2])
        if lo_x > hi_x:
            continue
        cx, cy = (lo_x + hi_x) / 2.0, (lo_y + hi_y) / 2.0
        r = 0.0
        for k in range(seg_os[o], seg_os[o + 1]):
            s = segs[seg_oi[k]]
            r = max(r, math.hypot(s[0] - cx, s[1] - cy), math.hypot(s[2] - cx, s[3] - cy))
        for k in range(circ_os[o], circ_os[o + 1]):
            c = circles[circ_oi[k]]
            r = max(r, math.hypot(c[0] - cx, c[1] - cy) + c[2])
        bx[o], by[o], br[o] = cx, cy, r * (1.0 + 1e-9) + 1e-6
    return bx, by, br


@jit
def _owner_value(x: float, y: float, o: int, geom: tuple[Any, ...], lists: tuple[Any, ...]) -> float:
    """:func:`owner_distance` of one point to one owner, from the owner's own elements (same order, same
    values)."""
    segs, reach, poly_edges, poly_start, circles = geom[0], geom[2], geom[3], geom[4], geom[6]
    seg_os, seg_oi, circ_os, circ_oi, poly_os, poly_oi = lists
    v = np.inf
    near = False
    for k in range(seg_os[o], seg_os[o + 1]):
        j = seg_oi[k]
        d = _segment_distance(x, y, segs[j])
        if d < v:
            v = d
        if d <= reach[j]:
            near = True
    if near:
        n_poly = poly_start.shape[0]
        for k in range(poly_os[o], poly_os[o + 1]):
            p = poly_oi[k]
            b = poly_start[p + 1] if p + 1 < n_poly else poly_edges.shape[0]
            if _inside(x, y, poly_edges, poly_start[p], b):
                v = -v
                break
    for k in range(circ_os[o], circ_os[o + 1]):
        c = circles[circ_oi[k]]
        d = math.hypot(x - c[0], y - c[1]) - c[2]
        if d < v:
            v = d
    return v


@jit
def _pruned_owner_columns(out: FloatArray, c0: int, px: FloatArray, py: FloatArray, rows: IntArray,
                          radius: FloatArray, geom: tuple[Any, ...], lists: tuple[Any, ...], n_owners: int,
                          bounds: tuple[Any, ...], keep_below: float) -> None:
    """:func:`_owner_columns` (all wanted) where an owner whose bound says its clearance exceeds both
    ``keep_below`` and the row's smallest clearance to this geometry holds that bound instead; ``bounds``
    are :func:`owner_bounds` (computed here when they are not given: empty arrays)."""
    if n_owners == 0:
        return
    bx, by, br = bounds if bounds[0].shape[0] == n_owners else owner_bounds(geom, lists, n_owners)
    lb = np.empty(n_owners)
    for k in range(px.shape[0]):
        x, y, r_k = px[k], py[k], radius[rows[k]]
        first = _owner_lower_bounds(x, y, r_k, bx, by, br, lb)
        best = _owner_value(x, y, first, geom, lists) - r_k
        out[k, c0 + first] = best
        for o in range(n_owners):
            if o == first:
                continue
            if lb[o] > keep_below and lb[o] > best:
                out[k, c0 + o] = lb[o]
            else:
                v = _owner_value(x, y, o, geom, lists) - r_k
                out[k, c0 + o] = v
                if v < best:
                    best = v


@jit
def _robot_columns(out: FloatArray, c1: int, px: FloatArray, py: FloatArray, rows: IntArray, rx: FloatArray,
                   ry: FloatArray, radius: FloatArray, prune: bool, keep_below: float) -> None:
    """The robot columns of :func:`clearance_rows`; when pruning, a robot whose bound ``max(|dx|, |dy|) -
    radii`` (never above ``hypot - radii``) exceeds ``keep_below`` and the row's smallest robot clearance
    holds that bound."""
    n_rob = rx.shape[0]
    for k in range(px.shape[0]):
        x, y, own = px[k], py[k], rows[k]
        r_k = radius[own]
        if not prune:
            for j in range(n_rob):
                out[k, c1 + j] = math.hypot(x - rx[j], y - ry[j]) - r_k - radius[j]
            out[k, c1 + own] = np.inf
            continue
        first = -1
        first_lb = np.inf
        for j in range(n_rob):
            if j == own:
                out[k, c1 + j] = np.inf
                continue
            b = max(abs(x - rx[j]), abs(y - ry[j])) - r_k - radius[j]
            out[k, c1 + j] = b
            if first < 0 or b < first_lb:
                first, first_lb = j, b
        if first < 0:
            continue
        best = math.hypot(x - rx[first], y - ry[first]) - r_k - radius[first]
        out[k, c1 + first] = best
        for j in range(n_rob):
            if j == first or out[k, c1 + j] == np.inf:  # the best so far, or the row's own robot
                continue
            b = out[k, c1 + j]
            if b > keep_below and b > best:
                continue
            v = math.hypot(x - rx[j], y - ry[j]) - r_k - radius[j]
            out[k, c1 + j] = v
            if v < best:
                best = v


@jit
def clearance_rows(px: FloatArray, py: FloatArray, rows: IntArray, rx: FloatArray, ry: FloatArray,
                   radius: FloatArray, want_static: bool, want_movers: bool, lo: FloatArray,
                   static: tuple[Any, ...], movers: tuple[Any, ...], n_static: int, n_movers: int,
                   static_lists: tuple[Any, ...], mover_lists: tuple[Any, ...], static_bounds: tuple[Any, ...],
                   keep_below: float) -> FloatArray:
    """``World._group_rows``: footprint clearances (len(px), static + movers + robots) of the robots ``rows``
    placed at (px, py): per static owner and mover ``owner_distance - radius[rows[k]]`` (a group not wanted
    holds the row's lower bound ``lo[g, k]`` instead), per robot ``j`` ``hypot - radius[rows[k]] -
    radius[j]`` with the robots at (rx, ry), ``inf`` for the row's own robot.

    With ``keep_below`` finite (pruning), an entry may instead hold a lower bound of its value when that
    bound exceeds ``keep_below`` and the row's smallest entry of the same group (static, movers, robots): each
    group's smallest entry and every entry up to ``keep_below`` are still the true values. ``*_lists`` are
    the owners' elements (``OwnerDistance.lists``), ``static_bounds`` the static owners' :func:`owner_bounds`
    (the movers' are computed here)."""
    n, n_rob = px.shape[0], rx.shape[0]
    out = np.empty((n, n_static + n_movers + n_rob))
    prune = keep_below < np.inf
    if want_static and prune:
        _pruned_owner_columns(out, 0, px, py, rows, radius, static, static_lists, n_static, static_bounds,
                              keep_below)
    else:
        _owner_columns(out, 0, px, py, rows, radius, want_static, lo[0], static, n_static)
    if want_movers and prune:
        _pruned_owner_columns(out, n_static, px, py, rows, radius, movers, mover_lists, n_movers,
                              (np.zeros(0), np.zeros(0), np.zeros(0)), keep_below)
    else:
        _owner_columns(out, n_static, px, py, rows, radius, want_movers, lo[1], movers, n_movers)
    _robot_columns(out, n_static + n_movers, px, py, rows, rx, ry, radius, prune, keep_below)
    return out


@jit
def robot_rows(px: FloatArray, py: FloatArray, rows: IntArray, rx: FloatArray, ry: FloatArray, radius: FloatArray,
               keep_below: float) -> FloatArray:
    """The robot columns of :func:`clearance_rows` alone, (len(px), len(rx))."""
    out = np.empty((px.shape[0], rx.shape[0]))
    _robot_columns(out, 0, px, py, rows, rx, ry, radius, keep_below < np.inf, keep_below)
    return out


@jit
def _fraction(hi: float, c0: float, cs: float, shrink: float) -> float:
    """The secant's next trial fraction ``clip(nan_to_num(hi * c0 / (c0 - cs)) * shrink, 0, 1)``."""
    den = c0 - cs
    num = hi * c0
    if den == 0.0:  # IEEE division: +-inf, or nan for 0 / 0
        t = np.nan if num == 0.0 or num != num else (np.inf if (num > 0.0) == (math.copysign(1.0, den) > 0.0)
                                                       else -np.inf)
    else:
        t = num / den
    if t != t:
        return 0.0
    if t == np.inf:
        t = 1.7976931348623157e308
    elif t == -np.inf:
        t = -1.7976931348623157e308
    t = t * shrink
    if t < 0.0:
        return 0.0
    if t > 1.0:
        return 1.0
    return t


@jit
def secant_cut(x: FloatArray, y: FloatArray, dx: FloatArray, dy: FloatArray, b: IntArray, ox: FloatArray,
               oy: FloatArray, radius: FloatArray, want_static: bool, want_movers: bool, lo: FloatArray,
               c0: FloatArray, c1: FloatArray, static: tuple[Any, ...], movers: tuple[Any, ...], n_static: int,
               n_movers: int, static_lists: tuple[Any, ...], mover_lists: tuple[Any, ...],
               static_bounds: tuple[Any, ...], keep_below: float, shrink: float, tries: int
               ) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_]]:
    """``World._substep``'s cut-back of the blocked robots ``b`` (at ``x[k], y[k]`` moving by ``dx[k], dy[k]``;
    clearance ``c0[k]`` before the move, ``c1[k] < 0`` after it): up to ``tries`` secant steps on the
    clearance between fraction 0 and the last rejected fraction, each shrunk by ``shrink``, taking the first
    whose row's smallest entry (:func:`clearance_rows` against the robots at ``ox, oy``) is at least
    ``min(c0, 0) - 1e-12``. A robot already touching (``c0 <= 0``) stays. Returns the fractions, the rows
    at the fractions taken and which robots took one (the other rows are undefined)."""
    n = b.shape[0]
    s = np.zeros(n)
    cs = c1.copy()
    hi = np.ones(n)
    active = c0 > 0.0
    took = np.zeros(n, dtype=np.bool_)
    out = np.empty((n, n_static + n_movers + ox.shape[0]))
    trial = np.zeros(n)
    for _ in range(tries):
        idx = np.flatnonzero(active)
        if idx.shape[0] == 0:
            break
        for k in idx:
            trial[k] = _fraction(hi[k], c0[k], cs[k], shrink)
        px = x[idx] + trial[idx] * dx[idx]
        py = y[idx] + trial[idx] * dy[idx]
        lo_a = np.empty((2, idx.shape[0]))
        lo_a[0], lo_a[1] = lo[0][idx], lo[1][idx]
        rows = clearance_rows(px, py, b[idx], ox, oy, radius, want_static, want_movers, lo_a, static, movers,
                              n_static, n_movers, static_lists, mover_lists, static_bounds, keep_below)
        for m in range(idx.shape[0]):
            k = idx[m]
            ct = rows[m].min()
            if ct >= min(c0[k], 0.0) - 1e-12:
                s[k] = trial[k]
                out[k] = rows[m]
                took[k] = True
                active[k] = False
            elif trial[k] > 0.0:
                hi[k] = trial[k]
                cs[k] = ct
            else:
                active[k] = False
    return s, out, took


@jit
def push_out(px: float, py: float, i: int, r_i: float, dm: float, k: int, cth: float, sth: float,
             mover_segs: FloatArray, mover_seg_owner: IntArray, mover_circles: FloatArray,
             mover_circ_owner: IntArray, static: tuple[Any, ...], n_static: int, static_lists: tuple[Any, ...],
             static_bounds: tuple[Any, ...], x: FloatArray, y: FloatArray, radius: FloatArray, gap: float,
             tries: int) -> tuple[float, float]:
    """Where ``World._push_by_movers`` puts robot ``i`` (at px, py, radius ``r_i``, heading cos/sin ``cth,
    sth``) that overlaps mover ``k`` (its clearance ``dm`` < 0): along the normal from the mover's nearest
    surface point (the nearest circle point or segment point, ties to the smaller coordinates; from inside,
    through the centre) to ``gap`` outside it; if that overlaps the static objects or the robots at (x, y)
    more than the robot already does, as far towards it as ``tries`` bisection steps on
    :func:`static_robot_clearance` allow."""
    best_d, qx, qy = np.inf, np.inf, np.inf
    for j in range(mover_circles.shape[0]):
        if mover_circ_owner[j] != k:
            continue
        cx, cy, cr = mover_circles[j, 0], mover_circles[j, 1], mover_circles[j, 2]
        vx, vy = px - cx, py - cy
        L = math.hypot(vx, vy)
        if L == 0.0:
            L = 1e-12
        cand = (abs(L - cr), cx + vx / L * cr, cy + vy / L * cr)
        if cand < (best_d, qx, qy):
            best_d, qx, qy = cand
    seg_d, seg_j = np.inf, -1
    for j in range(mover_segs.shape[0]):
        if mover_seg_owner[j] == k:
            d = _segment_distance(px, py, mover_segs[j])
            if seg_j < 0 or d < seg_d:
                seg_d, seg_j = d, j
    if seg_j >= 0:
        sg = mover_segs[seg_j]
        ax, ay = sg[0], sg[1]
        ex, ey = sg[2] - ax, sg[3] - ay
        ll = ex * ex + ey * ey
        u = 0.0 if ll == 0.0 else ((px - ax) * ex + (py - ay) * ey) / ll
        u = min(max(u, 0.0), 1.0)
        cand = (seg_d, ax + u * ex, ay + u * ey)
        if cand < (best_d, qx, qy):
            best_d, qx, qy = cand
    if dm + r_i < 0.0:  # the centre is inside the mover
        nx, ny = qx - px, qy - py
    else:
        nx, ny = px - qx, py - qy
    L = math.hypot(nx, ny)
    if L < 1e-12:
        nx, ny, L = cth, sth, 1.0
    newx, newy = qx + nx / L * (r_i + gap), qy + ny / L * (r_i + gap)
    before = static_robot_clearance(px, py, i, r_i, static, n_static, static_lists, static_bounds, x, y,
                                    radius)
    after = static_robot_clearance(newx, newy, i, r_i, static, n_static, static_lists, static_bounds, x, y,
                                   radius)
    floor = min(before, 0.0) - 1e-12
    if after < floor:
        lo, hi = 0.0, 1.0
        for _ in range(tries):
            mid = (lo + hi) / 2.0
            c = static_robot_clearance(px + mid * (newx - px), py + mid * (newy - py), i, r_i, static, n_static,
                                       static_lists, static_bounds, x, y, radius)
            if c >= floor:
                lo = mid
            else:
                hi = mid
        newx, newy = px + lo * (newx - px), py + lo * (newy - py)
    return newx, newy


@jit
def track_rows(D: FloatArray, rows: IntArray, in_contact: npt.NDArray[np.bool_], c0: int, c1: int, eps: float,
               release: float) -> tuple[IntArray, npt.NDArray[np.bool_], FloatArray]:
    """``World._track_rows`` and ``World._budgets`` on the clearance rows ``D`` of the robots ``rows``: an
    entry touches at ``<= eps``; a contact starts when it touches and holds while ``<= release``
    (``in_contact[rows[k]]`` is updated in place). Returns the (row, column) pairs whose contact started
    (row-major order), whether each row touches anything, and the budgets (3, rows): each group's smallest
    entry (static ``:c0``, movers ``c0:c1``, robots ``c1:``) less ``release``."""
    n, m = D.shape
    pairs = np.empty((n * m, 2), dtype=np.intp)
    n_new = 0
    touched = np.zeros(n, dtype=np.bool_)
    budgets = np.full((3, n), np.inf)
    for k in range(n):
        i = rows[k]
        for j in range(m):
            v = D[k, j]
            t = v <= eps
            prev = in_contact[i, j]
            state = v <= release if prev else t
            if state and not prev:
                pairs[n_new, 0], pairs[n_new, 1] = k, j
                n_new += 1
            in_contact[i, j] = state
            if t:
                touched[k] = True
            g = 0 if j < c0 else (1 if j < c1 else 2)
            if v < budgets[g, k]:
                budgets[g, k] = v
        for g in range(3):
            budgets[g, k] -= release
    return pairs[:n_new], touched, budgets


_warmed = False


def warm_up() -> None:
    """Compile (or load from the cache) every kernel once per process, with the argument types of the real
    calls, so that no simulated step pays for it; later calls return at once."""
    global _warmed
    if _warmed:
        return
    f2, i1, f1 = np.zeros((1, 4)), np.zeros(1, dtype=np.intp), np.zeros(1)
    geom = (f2, i1, f1, f2, i1, i1, np.zeros((1, 3)), i1)
    owner_distance(f1, f1, *geom, 1)
    lists = (np.zeros(2, dtype=np.intp), i1, np.zeros(2, dtype=np.intp), i1, np.zeros(2, dtype=np.intp), i1)
    bounds = owner_bounds(geom, lists, 1)
    static_robot_clearance(0.0, 0.0, 0, 0.0, geom, 1, lists, bounds, f1, f1, f1)
    for keep_below in (np.inf, 1.0):
        clearance_rows(f1, f1, i1, f1, f1, f1, True, True, np.zeros((2, 1)), geom, geom, 1, 1, lists, lists,
                       bounds, keep_below)
        secant_cut(f1, f1, f1, f1, i1, f1, f1, f1, True, True, np.zeros((2, 1)), f1, f1, geom, geom, 1, 1, lists,
                   lists, bounds, keep_below, 0.999, 4)
        robot_rows(f1, f1, i1, f1, f1, f1, keep_below)
    push_out(0.0, 0.0, 0, 0.25, -0.1, 0, 1.0, 0.0, f2, i1, np.zeros((1, 3)), i1, geom, 1, lists, bounds, f1, f1, f1,
             1e-6, 12)
    track_rows(np.zeros((1, 1)), i1, np.zeros((1, 1), dtype=np.bool_), 0, 0, 1e-3, 5e-3)
    starts, i2 = np.zeros(2, dtype=np.intp), np.zeros((1, 1), dtype=np.intp)
    cast_rays(f1, f1, f1, f1, f1.copy(), i1, i2, f2, i1, i2, np.zeros((1, 3)), f2, np.zeros((1, 3)), 1,
              starts, i1, np.zeros((1, 3)))
    fill_lists(np.zeros((1, 1), dtype=np.bool_), i1, i1.copy(), i2.copy())
    near_elements(f1, f1, f1, f1, f1, f1, np.zeros((1, 2)), f1)
    near_bodies(f1, f1, i1, f1, f1, False)
    _warmed = True
