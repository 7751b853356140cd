"""Voronoi cells on the decision grid and the neighbour graph they induce.

A grid point belongs to the nearest robot (ties to the lower id, so every
point has exactly one owner).  Two robots are Voronoi neighbours when their
cells touch across a grid edge (4-neighbourhood), the discrete version of
"their cells share an edge".
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial import KDTree, QhullError, Voronoi

from agent.estimate.grid import Grid

CANDIDATES = 4
"""Nearest robots a k-d tree proposes per grid point; the owner is chosen among them."""


def cell_labels(grid: Grid, positions: Mapping[int, np.ndarray]) -> np.ndarray:
    """Owner robot id of every grid point, shape (grid.n,).

    A k-d tree proposes each point's few nearest robots, so the cost grows as log n, not
    n; the owner is then chosen among them by the same squared distance and the same
    tie-break (the lower id) as a search over every robot, so the labels are that search's."""
    ids = np.array(sorted(positions))
    pos = np.array([positions[i] for i in ids], dtype=float)
    points = grid.points
    if len(ids) <= CANDIDATES:
        near = np.broadcast_to(np.arange(len(ids)), (len(points), len(ids)))
    else:
        near = np.sort(KDTree(pos).query(points, k=CANDIDATES)[1], axis=1)
    d2 = ((points[:, None, :] - pos[near]) ** 2).sum(axis=-1)
    return ids[near[np.arange(len(points)), np.argmin(d2, axis=1)]]


def neighbours(grid: Grid, labels: np.ndarray, robot: int) -> frozenset[int]:
    """Robots whose cells touch ``robot``'s cell across a grid edge."""
    img = grid.as_image(labels)
    pairs = [(img[:, :-1], img[:, 1:]), (img[:-1, :], img[1:, :])]
    found: set[int] = set()
    for a, b in pairs:
        touch = a != b
        found.update(b[touch & (a == robot)].tolist())
        found.update(a[touch & (b == robot)].tolist())
    return frozenset(found)


def delaunay_neighbours(positions: Mapping[int, np.ndarray], robot: int) -> frozenset[int]:
    """Robots whose Voronoi cells on the unbounded plane share a ridge with ``robot``'s (the
    DIAS authors' neighbours): with three robots, or fewer, every pair."""
    ids = sorted(positions)
    if len(ids) <= 3:
        return frozenset(ids) - {robot}
    pts = np.array([positions[i] for i in ids], dtype=float)
    try:
        ridges = Voronoi(pts).ridge_points
    except QhullError:  # all on one line: every pair of consecutive robots
        return frozenset(ids) - {robot}
    me = ids.index(robot)
    return frozenset(ids[int(b if a == me else a)] for a, b in ridges if me in (a, b))
