"""The perception stage: scans of any range sensor in, the points the planner sees out (not in the paper;
docs/planner.md, "Perception").

Every scan, the sonar's ring of a SIP or a laser sweep, arrives the same way (``Perception.add_scan``): each
reading's ray from its sensor to its end, and which ends are hits. The hits go to the obstacle memory
(``ObstacleMemory``: the recent surroundings and the free space the rays crossed) and, with
``PerceptionSettings.tracker``, to the tracker (``Tracker``: objects, their velocities and whether they move),
with the memory's moving-hit test as each hit's motion evidence (``ObstacleMemory.motion_evidence``: no
earlier hit supports it as static, and a ray saw its place free or it continues a moving hit).
``scene`` gives the planner its points with, for those on something moving, how fast each comes nearer and its
velocity: from the tracks, or without the tracker from the memory's own test (``points_and_motion``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from controller.planner.perception import ObstacleMemory, PerceptionSettings
from controller.planner.tracking import Tracker, TrackerSettings

__all__ = ["ARRIVAL", "Perception", "one_per_cell"]

FloatArray = NDArray[np.float64]

ARRIVAL = 0.15  # m/s, a point on a moving object approaches at least this fast (ObstacleMemory's ``arrival``)
SCAN_SPAN = 0.05  # s, points of one track this close in time to its newest are of its newest scan


class Perception:
    """The obstacle memory and, with the laser, the tracker, fed by every sensor's scans."""

    __slots__ = ("memory", "tracker")

    def __init__(self, settings: PerceptionSettings | None = None, tracking: TrackerSettings | None = None, *,
                 laser: bool = False) -> None:
        """``laser``: the planner reads a laser (the tracker runs with ``settings.tracker`` and history)."""
        self.memory = ObstacleMemory(settings)
        s = self.memory.settings
        self.tracker = Tracker(tracking) if laser and s.tracker and s.history else None

    def add_scan(self, t: float, origins: FloatArray, ends: FloatArray, hit: NDArray[np.bool_], *,
                 cell: float = 0.0) -> None:
        """One scan at ``t``: rays from ``origins`` (K, 2) to ``ends`` (K, 2), odometry frame, ``hit`` (K,) where
        an end is an echo (the rest reached the sensor's range). With ``cell`` > 0 (a laser's dense sweep) the
        memory keeps one hit per square cell of that size (``one_per_cell``), the tracker every hit. Without
        history the scan replaces the last, an empty one too (the paper's perception)."""
        hits = ends[hit]
        keep = one_per_cell(hits, cell) if cell > 0.0 else np.ones(hits.shape[0], dtype=bool)
        if self.tracker is not None:
            evidence = self.memory.motion_evidence(t, hits)
            ids = self.tracker.update(t, hits, evidence)
            self.memory.add(t, hits[keep], ids[keep], evidence[keep])
        elif hit.any() or not self.memory.settings.history:
            self.memory.add(t, hits[keep])
        self.memory.add_rays(t, origins, ends)

    def scene(self, t: float, x: float, y: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The points seen within the memory's time before ``t`` (M, 2), with the robot at (x, y): each one's
        approach rate (m/s, >= 0) and velocity (M, 2), 0 for what does not move.

        From the tracks: a moving track's points of its newest scan that passed the moving-hit test themselves
        (a static surface a mover's cluster touched did not), moved along its velocity to ``t``, approach at
        their radial speed towards the robot and at least ``ARRIVAL``; its points of earlier scans (the trail it
        left) are left out."""
        if self.tracker is None:
            return self.memory.points_and_motion(t, x, y)
        pts, ts, ids, evidence = self.memory.points_tracked(t)
        _pos, vel, _sigma, moving = self.tracker.moving(t)
        approach = np.zeros(pts.shape[0])
        velocity = np.zeros((pts.shape[0], 2))
        if moving.size == 0 or pts.shape[0] == 0:
            return pts, approach, velocity
        order = np.argsort(moving)
        k = np.searchsorted(moving[order], ids)
        k = np.where(k < moving.size, k, 0)
        on = moving[order][k] == ids
        row = order[k]
        newest = np.full(moving.size, -np.inf)
        np.maximum.at(newest, row[on], ts[on])
        newest_scan = on & (ts >= newest[row] - SCAN_SPAN)
        keep = ~on | newest_scan
        latest = newest_scan & evidence
        v = vel[row[latest]]
        out = pts.copy()
        out[latest] += v * (t - ts[latest])[:, None]
        to_robot = np.stack((x - out[latest, 0], y - out[latest, 1]), axis=1)
        radial = (v * to_robot).sum(axis=1) / np.maximum(np.hypot(to_robot[:, 0], to_robot[:, 1]), 1e-6)
        approach[latest] = np.maximum(radial, ARRIVAL)
        velocity[latest] = v
        return out[keep], approach[keep], velocity[keep]


def one_per_cell(points: FloatArray, cell: float) -> NDArray[np.bool_]:
    """Of ``points`` (K, 2), the first in each square cell of side ``cell`` of a grid fixed in the odometry
    frame. A laser's 181 echoes every 100 ms would otherwise outnumber the sonar's 16 in eq. 5's sum and in every
    cycle's cost; a grid fixed in the frame, unlike sectors of the sweep, keeps a static surface's points where
    they are as the robot moves (the memory's moving-hit test and the tracker would take points that slide along
    a wall for something moving)."""
    keep = np.zeros(points.shape[0], dtype=bool)
    if points.shape[0]:
        cells = np.floor(points / cell).astype(np.int64)
        _, first = np.unique(cells, axis=0, return_index=True)
        keep[first] = True
    return keep
