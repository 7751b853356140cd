"""Voronoi cells on the decision grid and the neighbour graph they induce.

A grid point belongs to the nearest robot (ties to the lower id, so every
point has exactly one owner).  Two robots are Voronoi neighbours when their
cells touch across a grid edge (4-neighbourhood), the discrete version of
"their cells share an edge".
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial import QhullError, Voronoi

from agent.estimate.grid import Grid


def cell_labels(grid: Grid, positions: Mapping[int, np.ndarray]) -> np.ndarray:
    """Owner robot id of every grid point, shape (grid.n,)."""
    ids = np.array(sorted(positions))
    pos = np.array([positions[i] for i in ids], dtype=float)
    d2 = ((grid.points[:, None, :] - pos[None, :, :]) ** 2).sum(axis=-1)
    return ids[np.argmin(d2, axis=1)]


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
