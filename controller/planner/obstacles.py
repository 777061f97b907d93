"""One point A_j per obstacle (paper §III-B: A_j is the point of obstacle j nearest the robot, eqs. 5, 15, 17).

The perception gives echoes, many per obstacle. ``obstacle_points`` groups them by single linkage: two points
closer than ``link`` belong to one obstacle (with ``link`` = the robot's diameter, a gap the robot cannot pass
through joins them), and each group is represented by its point nearest the robot.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_array
from scipy.sparse.csgraph import connected_components
from scipy.spatial import KDTree

__all__ = ["obstacle_points"]

FloatArray = NDArray[np.float64]


def obstacle_points(x: float, y: float, points: FloatArray, link: float) -> FloatArray:
    """The nearest point to (x, y) of each single-linkage group of ``points`` (M, 2) at distance ``link``.

    ``link`` ≤ 0 or fewer than two points: the points unchanged. The result keeps the order of the groups'
    first points."""
    n = points.shape[0]
    if link <= 0.0 or n < 2:
        return points
    pairs = KDTree(points).query_pairs(link, output_type="ndarray")
    if pairs.shape[0] == 0:
        return points
    graph = coo_array((np.ones(pairs.shape[0]), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    dist = np.hypot(points[:, 0] - x, points[:, 1] - y)
    order = np.lexsort((dist, labels))
    first = np.ones(n, dtype=bool)
    first[1:] = labels[order[1:]] != labels[order[:-1]]
    out: FloatArray = points[np.sort(order[first])]
    return out
