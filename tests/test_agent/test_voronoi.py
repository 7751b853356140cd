"""Tests for the discrete Voronoi cells and the neighbour graph.

References: brute-force nearest-robot search in a Python loop, and
``scipy.spatial.Voronoi`` ridge adjacency (continuous cells) clipped to the map.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.spatial import Voronoi

from agent.estimate.grid import Grid
from agent.estimate.voronoi import cell_labels, neighbours

GRID = Grid()


def _random_positions(rng, n: int, min_sep: float = 1.5) -> dict[int, np.ndarray]:
    pts: list[np.ndarray] = []
    while len(pts) < n:
        p = rng.uniform(0.5, 9.5, 2)
        if all(np.hypot(*(p - q)) >= min_sep for q in pts):
            pts.append(p)
    ids = rng.choice(100, size=n, replace=False)
    return {int(i): p for i, p in zip(ids, pts, strict=True)}


def _brute_force_owner(point, positions: dict[int, np.ndarray]) -> int:
    best_id, best_d = None, math.inf
    for rid in sorted(positions):
        px, py = positions[rid]
        d = (point[0] - px) ** 2 + (point[1] - py) ** 2
        if d < best_d:  # strict: ties stay with the lower id
            best_id, best_d = rid, d
    return best_id


@pytest.mark.parametrize("seed", range(4))
def test_cells_partition_grid_by_nearest_robot(seed: int) -> None:
    rng = np.random.default_rng(seed)
    positions = _random_positions(rng, n=2 + seed)
    labels = cell_labels(GRID, positions)
    assert labels.shape == (GRID.n,)
    assert set(labels.tolist()) <= set(positions)
    # union of the cells is every point, cells pairwise disjoint
    cells = {rid: set(np.flatnonzero(labels == rid).tolist()) for rid in positions}
    assert set().union(*cells.values()) == set(range(GRID.n))
    for a, b in itertools.combinations(cells, 2):
        assert not cells[a] & cells[b]
    assert sum(len(c) for c in cells.values()) == GRID.n
    # each robot inside the map owns the grid point nearest to it
    for rid, p in positions.items():
        nearest = int(np.argmin(((GRID.points - p) ** 2).sum(axis=1)))
        assert labels[nearest] == rid
    # owner = nearest robot, checked point by point on a subsample
    for idx in rng.choice(GRID.n, size=300, replace=False):
        assert labels[idx] == _brute_force_owner(GRID.points[idx].tolist(), positions)


def test_ties_go_to_lower_id() -> None:
    grid = Grid(size=51)  # step 0.2: the line x = 5 is on the grid
    positions = {7: np.array([7.0, 5.0]), 3: np.array([3.0, 5.0])}
    labels = grid.as_image(cell_labels(grid, positions))
    mid = int(np.flatnonzero(np.isclose(grid.xs, 5.0))[0])
    assert grid.xs[mid] == 5.0
    np.testing.assert_array_equal(labels[:, mid], 3)
    np.testing.assert_array_equal(labels[:, :mid], 3)
    np.testing.assert_array_equal(labels[:, mid + 1 :], 7)


@pytest.mark.parametrize("n", [5, 12, 50, 100])
def test_a_large_teams_cells_are_the_exhaustive_searchs(n: int) -> None:
    """Beyond 4 robots a k-d tree proposes each point's nearest few; every point's owner
    is still the nearest robot of all (pure Python, every point), ties to the lower id."""
    rng = np.random.default_rng(n)
    ids, points = rng.permutation(n), rng.uniform(0, 10, (n, 2))
    positions = {int(i): p for i, p in zip(ids, points, strict=True)}
    labels = cell_labels(GRID, positions)
    assert [int(x) for x in labels] == [
        _brute_force_owner(q.tolist(), positions) for q in GRID.points
    ]


def test_ties_go_to_lower_id_in_a_large_team() -> None:
    grid = Grid(size=51)  # step 0.2: the lines x = 5 and y = 5 are on the grid
    positions = {10 + k: np.array([3.0 + 4 * (k % 2), 1.0 + 2 * (k // 2)]) for k in range(8)}
    labels = cell_labels(grid, positions)
    assert [int(x) for x in labels] == [
        _brute_force_owner(q.tolist(), positions) for q in grid.points
    ]
    mid = int(np.flatnonzero(np.isclose(grid.xs, 5.0))[0])
    assert set(grid.as_image(labels)[:, mid].tolist()) == {10, 12, 14, 16}  # the lower of pairs


def test_single_robot_owns_everything() -> None:
    labels = cell_labels(GRID, {4: np.array([2.0, 3.0])})
    np.testing.assert_array_equal(labels, 4)
    assert neighbours(GRID, labels, 4) == frozenset()


def test_two_robots_are_neighbours() -> None:
    positions = {0: np.array([2.0, 8.0]), 5: np.array([7.0, 1.0])}
    labels = cell_labels(GRID, positions)
    assert neighbours(GRID, labels, 0) == frozenset({5})
    assert neighbours(GRID, labels, 5) == frozenset({0})


def test_three_in_a_line_outer_not_neighbours() -> None:
    positions = {1: np.array([1.0, 5.0]), 2: np.array([5.0, 5.0]), 3: np.array([9.0, 5.0])}
    labels = cell_labels(GRID, positions)
    assert neighbours(GRID, labels, 1) == frozenset({2})
    assert neighbours(GRID, labels, 2) == frozenset({1, 3})
    assert neighbours(GRID, labels, 3) == frozenset({2})


@pytest.mark.parametrize("seed", range(5))
def test_neighbours_symmetric(seed: int) -> None:
    rng = np.random.default_rng(50 + seed)
    positions = _random_positions(rng, n=6, min_sep=1.0)
    labels = cell_labels(GRID, positions)
    nb = {rid: neighbours(GRID, labels, rid) for rid in positions}
    for a, others in nb.items():
        assert a not in others
        assert others <= set(positions)
        for b in others:
            assert a in nb[b]


# -- comparison with the continuous Voronoi diagram -------------------------------
def _clip_length(p0: np.ndarray, p1: np.ndarray, lo: float, hi: float) -> float:
    """Length of the segment p0-p1 inside the square [lo, hi]^2 (Liang-Barsky)."""
    d = p1 - p0
    t0, t1 = 0.0, 1.0
    for axis in range(2):
        for p, q in ((-d[axis], p0[axis] - lo), (d[axis], hi - p0[axis])):
            if p == 0.0:
                if q < 0.0:
                    return 0.0
            else:
                t = q / p
                if p < 0.0:
                    t0 = max(t0, t)
                else:
                    t1 = min(t1, t)
    return max(0.0, t1 - t0) * float(np.hypot(*d))


def _distance_to_square(p0: np.ndarray, p1: np.ndarray, lo: float, hi: float) -> float:
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    pts = p0 + t * (p1 - p0)
    out = np.maximum(0.0, np.maximum(lo - pts, pts - hi))
    return float(np.hypot(out[:, 0], out[:, 1]).min())


def _scipy_adjacency(positions: dict[int, np.ndarray], lo: float, hi: float, margin: float):
    """Pairs whose continuous Voronoi cells share an edge inside the map.

    Far-away dummy sites make every ridge between real sites finite without
    changing the diagram near the map.  Returns None when some ridge is too
    close to the map boundary (or too short inside it) for the discrete grid to
    resolve unambiguously.
    """
    ids = sorted(positions)
    far = 1e3
    dummies = [(-far, -far), (-far, far), (far, -far), (far, far), (0, far), (0, -far)]
    dummies += [(far, 0), (-far, 0)]
    sites = np.vstack([np.array([positions[i] for i in ids]), np.array(dummies, dtype=float)])
    vor = Voronoi(sites)
    adjacent: set[frozenset[int]] = set()
    for (a, b), verts in zip(vor.ridge_points, vor.ridge_vertices, strict=True):
        if a >= len(ids) or b >= len(ids):
            continue
        assert -1 not in verts
        p0, p1 = vor.vertices[verts[0]], vor.vertices[verts[1]]
        length = _clip_length(p0, p1, lo, hi)
        if length > 3 * margin:
            adjacent.add(frozenset({ids[a], ids[b]}))
        elif length > 0.0 or _distance_to_square(p0, p1, lo, hi) < 2 * margin:
            return None
    return adjacent


def test_neighbours_match_scipy_voronoi() -> None:
    step = GRID.extent[0] / (GRID.size - 1)
    rng = np.random.default_rng(2024)
    checked = 0
    non_trivial = 0
    for _ in range(60):
        positions = _random_positions(rng, n=int(rng.integers(3, 8)), min_sep=1.5)
        expected = _scipy_adjacency(positions, 0.0, 10.0, step)
        if expected is None:
            continue
        labels = cell_labels(GRID, positions)
        got = {frozenset({a, b}) for a in positions for b in neighbours(GRID, labels, a)}
        assert got == expected, positions
        checked += 1
        all_pairs = len(positions) * (len(positions) - 1) // 2
        non_trivial += len(expected) < all_pairs
        if checked >= 15:
            break
    assert checked >= 15
    assert non_trivial >= 5  # some configurations have non-adjacent pairs
