"""Perception: the obstacle memory built from the sonar (not in the paper; docs/planner.md, "Perception").

The paper's field (eq. 5) sums over the obstacles the robot sees now. A Pioneer's sonar returns a handful of
echoes per 100 ms SIP, so the planner keeps the recent ones (``ObstacleMemory``), forgets those a later ray
saw through, and tells the echoes of moving things from static surfaces. ``PerceptionSettings.history``
False is the paper's perception: the points of the newest scan alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["ObstacleMemory", "PerceptionSettings"]

FloatArray = NDArray[np.float64]

GRID_CELL = 0.05  # m, the free-space grid's cell (ObstacleMemory)
GRID_HALF = 15.0  # m, the grid covers ±GRID_HALF of the odometry origin
MOVING_LINK = 0.3  # m, a moving hit this close to one of an earlier scan is the same object (ObstacleMemory)
MOVING_CHAIN_S = 0.5  # s, ... when that one is at most this old
TRACK_RADIUS = 0.5  # m, a moving hit's velocity is fitted to the moving hits this close ...
TRACK_WINDOW_S = 1.5  # s, ... of the last this many seconds


@dataclass(frozen=True, slots=True)
class PerceptionSettings:
    """The obstacle memory's settings (``ObstacleMemory``'s arguments of the same meaning)."""

    history: bool = True  # False: the newest scan alone (the paper), no memory, no free space, nothing moving
    memory_s: float = 0.6  # s, how long an echo is remembered
    thin: float = 0.03  # m, a new echo this close to a remembered one replaces it
    capacity: int = 512
    free_space_s: float = 2.0  # s, a hit in a cell a ray saw free this recently can be moving ...
    free_margin: float = 0.1  # m, ... (a ray's cells count free up to this short of its end)
    static_support: float = 0.05  # m, ... unless an earlier hit lies this close ...
    static_age: float = 0.5  # s, ... and is at least this old ...
    static_history: float = 2.0  # s, ... and at most this old
    moving_confirm_s: float = 0.3  # s, a moving hit counts once one of an earlier scan this recent confirms it
    tracker: bool = True  # with the laser: what moves from the tracker's objects (controller.planner.tracking)
    laser_cell: float = 0.1  # m, the memory keeps one hit of a laser sweep per square cell this wide (0: all)

    def __post_init__(self) -> None:
        if not self.memory_s > 0.0:
            raise ValueError(f"memory_s must be positive, got {self.memory_s}")
        if self.thin < 0.0 or self.capacity < 16:
            raise ValueError("thin must be >= 0 and capacity >= 16")
        if self.free_space_s <= 0.1 or self.free_margin < 0.0 or self.static_support < 0.0:
            raise ValueError("free_space_s must exceed 0.1 s; free_margin and static_support must be >= 0")
        if not 0.0 <= self.laser_cell <= 1.0:
            raise ValueError(f"laser_cell must be between 0 and 1 m, got {self.laser_cell}")
        if self.moving_confirm_s < 0.0 or not 0.0 < self.static_age < self.static_history:
            raise ValueError("moving_confirm_s must be >= 0 and 0 < static_age < static_history")


class ObstacleMemory:
    """Recent sonar endpoints in the odometry frame, with timestamps, and which of them are on something moving.

    The caller adds only real hits (a reading at the sonar's maximum range is no obstacle). A point is kept
    for ``memory_s`` seconds (default 0.6 s: a real Pioneer fires each transducer once every 8 × 40 ms =
    0.32 s, so the memory holds about two sweeps of the ring, while a mover at 0.5 m/s leaves a trail of at
    most 0.3 m). A new point closer than ``thin`` to a remembered point replaces it (position and time):
    repeated echoes off the same spot are not summed again and again in eq. 5, and a sliding echo off a
    moving obstacle is updated instead of smeared. At most ``capacity`` points; the oldest slot is reused.

    Not in the paper (docs/planner.md, "Perception"): with rays (``add_rays``) every hit is classified when it
    is added, as *moving* or static. Odometry is exact over seconds and a static surface stays where it is in
    the odometry frame, so a static hit has *support*: an earlier hit within ``static_support`` m, between
    ``static_age`` and ``static_history`` s old (a mover at 0.3 m/s has moved 15 cm in 0.5 s). A hit without
    support is moving when a ray saw its place free (a 5 cm cell crossed, more than ``free_margin`` before
    the ray's end, between 0.1 and ``free_space_s`` s ago) or when it lies within ``MOVING_LINK`` m of a moving hit
    of the last ``MOVING_CHAIN_S`` s (the same object, scan after scan). It counts (``points_and_motion``) once
    confirmed: a moving hit of an earlier scan, at most ``moving_confirm_s`` s older, lies within ``MOVING_LINK`` m
    (0: at once). A static surface seen past by a grazing ray looks moving once here and there, a mover scan
    after scan.

    Without ``history`` (the paper's perception) the memory holds the newest scan alone: ``add`` forgets every
    earlier point and ``add_rays`` does nothing, so no hit is classified as moving.
    """

    __slots__ = (
        "_count",
        "_fit",
        "_free_t",
        "_has_rays",
        "_hist_moving",
        "_hist_t",
        "_hist_xy",
        "_moving",
        "_next",
        "_scans",
        "_t",
        "_track",
        "_xy",
        "settings",
    )

    def __init__(self, settings: PerceptionSettings | None = None) -> None:
        self.settings = s = PerceptionSettings() if settings is None else settings
        capacity = s.capacity
        n = 2 * int(GRID_HALF / GRID_CELL)
        self._free_t = np.full((n, n), -np.inf)  # per 5 cm cell within ±GRID_HALF m: last time a ray crossed it
        self._moving = np.zeros(capacity, dtype=bool)  # per slot: the point is a (confirmed) moving hit
        self._track = np.full(capacity, -1, dtype=np.intp)  # per slot: the tracker's id of its object (-1: none)
        self._xy = np.zeros((capacity, 2))
        self._t = np.full(capacity, -np.inf)
        self._next = 0
        self._count = 0
        self._has_rays = False
        self._hist_t = np.zeros(0)  # every hit of the last support_history s: time, position, moving (raw)
        self._hist_xy = np.zeros((0, 2))
        self._hist_moving = np.zeros(0, dtype=bool)
        self._scans = 0  # scans classified so far: the hit history's version
        # the last velocity fit (``_track_velocity``): (history version, scan time, points) -> (velocities, fitted)
        self._fit: tuple[tuple[int, float, bytes], FloatArray, NDArray[np.bool_]] | None = None

    def clear(self) -> None:
        self._t.fill(-np.inf)
        self._next = 0
        self._count = 0
        self._has_rays = False
        self._scans += 1
        self._fit = None
        self._free_t.fill(-np.inf)
        self._moving.fill(False)
        self._track.fill(-1)
        self._hist_t = np.zeros(0)
        self._hist_xy = np.zeros((0, 2))
        self._hist_moving = np.zeros(0, dtype=bool)

    def add_rays(self, t: float, origins: FloatArray, ends: FloatArray, *, width: float = 0.04,
                 margin: float = 0.08) -> None:
        """Remember the free space of one scan: each reading's ray from its transducer ``origins`` (K, 2) to its
        endpoint ``ends`` (K, 2) (the echo, or the point at maximum range when nothing was seen).

        Not in the paper (docs/planner.md, "Perception"). A remembered point that one of these rays passes
        through (within ``width`` of the ray, more than ``margin`` before its end) is no longer there: it is
        forgotten at once instead of after ``memory_s`` s, so a mover leaves no trail of stale points. The cells
        the rays cross are marked free for the moving-hit test.
        """
        o = np.asarray(origins, dtype=np.float64).reshape(-1, 2)
        e = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
        if o.shape[0] == 0 or not self.settings.history:
            return
        self._has_rays = True
        self._mark_free(t, o, e)
        live = np.flatnonzero((self._t >= t - self.settings.memory_s) & (self._t < t))
        if live.size:
            crossed = _through(self._xy[live], o, e, width, margin)
            self._t[live[crossed]] = -np.inf

    def add(self, t: float, points: FloatArray, tracks: NDArray[np.intp] | None = None,
            evidence: NDArray[np.bool_] | None = None) -> None:
        """Remember the hits ``points`` (K, 2) seen at time ``t`` (s); ``tracks`` (K,): the tracker's id of each
        one's object (``controller.planner.tracking``) and ``evidence`` (K,) their ``motion_evidence``, which
        then tell what moves instead of the memory's own test (``points_tracked``)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if not self.settings.history:
            self._replace(t, pts)
            return
        if pts.shape[0] == 0:
            return
        ids = np.full(pts.shape[0], -1, dtype=np.intp) if tracks is None else np.asarray(tracks, dtype=np.intp)
        if tracks is None:
            flags = self._classify(t, pts)
        else:
            flags = np.zeros(pts.shape[0], dtype=bool) if evidence is None else np.asarray(evidence, dtype=bool)
        if self.settings.thin > 0.0 and self._count:
            from controller.planner.scan_kernels import nearest_slots

            live = self._t >= t - self.settings.memory_s
            j, close = nearest_slots(np.ascontiguousarray(pts), self._xy, live, self.settings.thin)
            if close.any():
                self._xy[j[close]] = pts[close]
                self._t[j[close]] = t
                self._moving[j[close]] = flags[close]
                self._track[j[close]] = ids[close]
                pts, flags, ids = pts[~close], flags[~close], ids[~close]
        k = pts.shape[0]
        if k == 0:
            return
        if k > self.settings.capacity:
            k = self.settings.capacity
            pts, flags, ids = pts[-k:], flags[-k:], ids[-k:]
        slots = (self._next + np.arange(k)) % self.settings.capacity
        self._xy[slots] = pts
        self._t[slots] = t
        self._moving[slots] = flags
        self._track[slots] = ids
        self._next = int((self._next + k) % self.settings.capacity)
        self._count = min(self._count + k, self.settings.capacity)

    def _replace(self, t: float, pts: FloatArray) -> None:
        """Without ``history``: the scan's points (the last ``capacity`` of them) replace every remembered one; none is
        moving (no rays, no history)."""
        pts = pts[-self.settings.capacity :]
        k = pts.shape[0]
        self._t.fill(-np.inf)
        self._xy[:k] = pts
        self._t[:k] = t
        self._moving[:k] = False
        self._track[:k] = -1
        self._next = k % self.settings.capacity
        self._count = k

    def _classify(self, t: float, pts: FloatArray) -> NDArray[np.bool_]:
        """Which hits of a scan at ``t`` are moving (and confirmed); the scan joins the hit history."""
        _moving, counted = self._moving_test(t, pts)
        return counted if self._has_rays else np.zeros(pts.shape[0], dtype=bool)

    def motion_evidence(self, t: float, points: FloatArray) -> NDArray[np.bool_]:
        """Which hits of a scan at ``t`` pass the moving-hit test (the class docstring), unconfirmed: the tracker's
        motion evidence (``controller.planner.sensing``). The scan joins the hit history, as ``add`` would
        have it join."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        moving, _counted = self._moving_test(t, pts)
        return moving if self._has_rays else np.zeros(pts.shape[0], dtype=bool)

    def _moving_test(self, t: float, pts: FloatArray) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """The moving-hit test of a scan at ``t``: moving, and moving and confirmed; the scan joins the history."""
        n = pts.shape[0]
        recent = self._hist_t >= t - self.settings.static_history
        self._hist_t, self._hist_xy = self._hist_t[recent], self._hist_xy[recent]
        self._hist_moving = self._hist_moving[recent]
        from controller.planner.scan_kernels import history_links  # numba: loaded with the first scan

        s = self.settings
        supported, chained, confirmed = history_links(
            np.ascontiguousarray(pts), self._hist_xy, self._hist_t, self._hist_moving, t, s.static_support,
            s.static_age, MOVING_LINK, MOVING_CHAIN_S, s.moving_confirm_s)
        moving: NDArray[np.bool_] = ~supported & (self.seen_free(t, pts) | chained)
        counted = moving & confirmed if s.moving_confirm_s > 0.0 else moving
        self._hist_t = np.concatenate((self._hist_t, np.full(n, t)))
        self._hist_xy = np.concatenate((self._hist_xy, pts))
        self._hist_moving = np.concatenate((self._hist_moving, moving))
        self._scans += 1
        return moving, counted

    def seen_free(self, t: float, points: FloatArray) -> NDArray[np.bool_]:
        """Which of ``points`` (K, 2) lie where a ray saw free space between 0.1 and ``free_space_s`` s before
        ``t``: motion evidence, as something static would have stopped that ray (``add_rays``)."""
        i, j, inside = self._cells(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        free = self._free_t[i, j]
        out: NDArray[np.bool_] = inside & (free >= t - self.settings.free_space_s) & (free <= t - 0.1)
        return out

    def points_tracked(self, t: float) -> tuple[FloatArray, FloatArray, NDArray[np.intp], NDArray[np.bool_]]:
        """``points(t)`` with each one's time, tracker id (-1: none) and motion evidence (``add``)."""
        keep = (self._t >= t - self.settings.memory_s) & (self._t <= t)
        return self._xy[keep], self._t[keep], self._track[keep], self._moving[keep]

    def _cells(self, pts: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
        n = self._free_t.shape[0]
        ij = np.floor((pts + GRID_HALF) / GRID_CELL).astype(np.intp)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < n) & (ij[:, 1] >= 0) & (ij[:, 1] < n)
        return np.where(ok, ij[:, 0], 0), np.where(ok, ij[:, 1], 0), ok

    def _mark_free(self, t: float, origins: FloatArray, ends: FloatArray) -> None:
        """Mark the cells along each ray, up to ``free_margin`` before its end, free at ``t``."""
        from controller.planner.scan_kernels import mark_free_cells  # numba: loaded when a ray first comes

        mark_free_cells(self._free_t, np.ascontiguousarray(origins), np.ascontiguousarray(ends), t,
                         self.settings.free_margin, GRID_CELL, GRID_HALF)

    def points(self, t: float) -> FloatArray:
        """The points seen within the last ``memory_s`` seconds before ``t``: (M, 2)."""
        keep = (self._t >= t - self.settings.memory_s) & (self._t <= t)
        out: FloatArray = self._xy[keep]
        return out

    def points_and_approach(
        self, t: float, x: float, y: float, *, link: float = 0.4, min_age: float = 0.25, newest: float = 0.05,
        arrival: float = 0.15,
    ) -> tuple[FloatArray, FloatArray]:
        """``points_and_motion`` without the velocities."""
        pts, approach, _vel = self.points_and_motion(t, x, y, link=link, min_age=min_age, newest=newest,
                                                     arrival=arrival)
        return pts, approach

    def points_and_motion(
        self, t: float, x: float, y: float, *, link: float = 0.4, min_age: float = 0.25, newest: float = 0.05,
        arrival: float = 0.15,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The points of ``points(t)`` and, for each, how fast it approaches the robot at (x, y) (m/s, ≥ 0), and
        its velocity estimate (M, 2) (0 where the approach is 0).

        Not in the paper (docs/planner.md, "Perception"). Distances are taken from the robot's
        *current* position, so a static point is as far in an old scan as in the newest one and the robot's own
        motion cancels out. For each point of the newest scan (within ``newest`` s of the latest time), the
        remembered points at least ``min_age`` s older and within ``link`` m of it (the same object, most
        likely) are found; if the nearest of them to the robot is farther than the new point, the object came
        nearer: approach = (d_old − d_new) / (age difference), and the velocity is the displacement from the
        nearest of them over its age. Older points and points with no such partner get 0.

        With rays (``add_rays``) only the newest scan's moving hits (the class docstring) count, and each
        approaches at least at ``arrival`` m/s (towards the robot when no older partner gives a velocity).
        """
        keep = (self._t >= t - self.settings.memory_s) & (self._t <= t)
        pts: FloatArray = self._xy[keep]
        ts = self._t[keep]
        approach = np.zeros(pts.shape[0])
        vel = np.zeros((pts.shape[0], 2))
        if pts.shape[0] == 0:
            return pts, approach, vel
        t_new = float(ts.max())
        newest_scan = ts >= t_new - newest
        new = np.flatnonzero(newest_scan & self._moving[keep]) if self._has_rays else np.flatnonzero(newest_scan)
        old = np.flatnonzero(ts <= t_new - min_age)
        if new.size == 0 or (old.size == 0 and not self._has_rays):
            return pts, approach, vel
        floor = arrival if self._has_rays else 0.0
        d = np.hypot(pts[:, 0] - x, pts[:, 1] - y)
        towards = np.stack((x - pts[new, 0], y - pts[new, 1]), axis=1) / np.maximum(d[new], 1e-6)[:, None]
        rate = np.full(new.size, floor)
        est = floor * towards
        if old.size:
            sep2 = (pts[new, None, 0] - pts[old, 0]) ** 2 + (pts[new, None, 1] - pts[old, 1]) ** 2
            partner = sep2 < link * link
            d_old = np.where(partner, d[old][None, :], np.inf)
            j = np.argmin(d_old, axis=1)
            best = d_old[np.arange(new.size), j]
            linked = np.isfinite(best)
            rate = np.where(linked, (best - d[new]) / np.maximum(t_new - ts[old][j], 1e-3), floor)
            near = np.argmin(np.where(partner, sep2, np.inf), axis=1)  # the old point nearest to each new
            disp = (pts[new] - pts[old][near]) / np.maximum(t_new - ts[old][near], 1e-3)[:, None]
            est = np.where(linked[:, None], disp, est)
        if self._has_rays:
            est = self._track_velocity(pts[new], t_new, est)
        approach[new] = np.maximum(rate, floor)
        vel[new] = np.where((approach[new] > 0.0)[:, None], est, 0.0)
        return pts, approach, vel

    def _track_velocity(self, pts: FloatArray, t_new: float, fallback: FloatArray) -> FloatArray:
        """The velocity of each moving hit ``pts`` (K, 2): the least-squares line through the moving hits of the
        last ``TRACK_WINDOW_S`` s within ``TRACK_RADIUS`` m of it, position against time (x and y apart), where
        at least 4 such hits span 0.2 s; ``fallback`` elsewhere. Hits off different parts of a mover's surface
        scatter about its path, and a fit over a second and a half of them finds its direction far better than
        the displacement from one older point (docs/planner.md, "Perception"). The fit changes only with a new
        scan (every 100 ms), so the control cycles between two scans reuse it."""
        key = (self._scans, t_new, pts.tobytes())
        if self._fit is None or self._fit[0] != key:
            self._fit = (key, *self._fit_lines(pts, t_new))
        _key, vel, ok = self._fit
        return np.where(ok[:, None], vel, fallback)

    def _fit_lines(self, pts: FloatArray, t_new: float) -> tuple[FloatArray, NDArray[np.bool_]]:
        """``_track_velocity``'s fits (K, 2) and where there was one (K,)."""
        out = np.zeros((pts.shape[0], 2))
        age = t_new - self._hist_t
        near = (pts[:, None, 0] - self._hist_xy[:, 0]) ** 2 + (pts[:, None, 1] - self._hist_xy[:, 1]) ** 2
        sel = (near < TRACK_RADIUS * TRACK_RADIUS) & self._hist_moving & (age <= TRACK_WINDOW_S)
        n = sel.sum(axis=1)
        t_mean = (sel * self._hist_t).sum(axis=1) / np.maximum(n, 1)
        dt = np.where(sel, self._hist_t[None, :] - t_mean[:, None], 0.0)
        span = np.where(sel, self._hist_t, -np.inf).max(axis=1) - np.where(sel, self._hist_t, np.inf).min(axis=1)
        ok: NDArray[np.bool_] = (n >= 4) & (span >= 0.2)
        if ok.any():
            var = (dt[ok] * dt[ok]).sum(axis=1)
            out[ok] = (dt[ok] @ self._hist_xy) / var[:, None]  # Σ (t − t̄) p; Σ (t − t̄) = 0: the mean drops out
        return out, ok

    def __len__(self) -> int:
        return int(np.count_nonzero(np.isfinite(self._t)))


def _through(
    points: FloatArray, origins: FloatArray, ends: FloatArray, width: float, margin: float
) -> NDArray[np.bool_]:
    """For each point (N, 2): does a ray origin → end (R rays) pass within ``width`` of it, more than ``margin``
    before the ray's end (so the reading saw past the point)? ``(N,)``."""
    u = ends - origins
    length = np.hypot(u[:, 0], u[:, 1])
    ok = length > 1e-9
    ux = np.where(ok, u[:, 0] / np.where(ok, length, 1.0), 0.0)
    uy = np.where(ok, u[:, 1] / np.where(ok, length, 1.0), 0.0)
    rx = points[:, None, 0] - origins[:, 0]
    ry = points[:, None, 1] - origins[:, 1]
    along = rx * ux + ry * uy
    lateral = np.abs(rx * uy - ry * ux)
    hit = ok & (along > 0.0) & (along < length - margin) & (lateral < width)
    out: NDArray[np.bool_] = np.asarray(hit.any(axis=1), dtype=bool)
    return out

