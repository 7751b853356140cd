"""Tests for candidate-source detection: strict local maxima and sub-grid refinement.

References: analytically placed peaks (sums of Gaussians, paraboloids) whose
true locations are known, and brute-force nearest-grid-point search.
"""

from __future__ import annotations

import numpy as np
import pytest

from agent.estimate.grid import Grid
from agent.estimate.peaks import candidate_peaks, local_maxima, refine

GRID = Grid()
STEP = GRID.extent / (GRID.size - 1)


def _gaussians(points: np.ndarray, centres, sigma: float = 1.0, amps=None) -> np.ndarray:
    amps = np.ones(len(centres)) if amps is None else amps
    out = np.zeros(len(points))
    for c, a in zip(centres, amps, strict=True):
        out += a * np.exp(-((points - np.asarray(c)) ** 2).sum(axis=1) / (2 * sigma**2))
    return out


def _nearest_index(p) -> int:
    return int(np.argmin(((GRID.points - np.asarray(p)) ** 2).sum(axis=1)))


def _off_grid_peak(ix: int, iy: int, fx: float, fy: float) -> np.ndarray:
    """A point offset from grid node (ix, iy) by (fx, fy) grid steps."""
    return np.array([GRID.xs[ix] + fx * STEP[0], GRID.ys[iy] + fy * STEP[1]])


def test_local_maxima_of_sum_of_gaussians_at_nearest_grid_points() -> None:
    centres = [(2.31, 7.07), (7.64, 2.88), (8.1, 8.3)]
    values = _gaussians(GRID.points, centres, sigma=0.8, amps=np.array([1.0, 0.6, 0.3]))
    got = local_maxima(GRID, values)
    expected = sorted(_nearest_index(c) for c in centres)
    assert sorted(got.tolist()) == expected
    # the index layout is iy * size + ix
    iy, ix = divmod(expected[0], GRID.size)
    np.testing.assert_allclose(GRID.points[expected[0]], [GRID.xs[ix], GRID.ys[iy]])


def test_local_maxima_at_border_and_corner() -> None:
    # a maximum on the edge of the map is still a strict local maximum
    values = _gaussians(GRID.points, [(0.0, 10.0), (5.3, 0.0)], sigma=1.0)
    assert sorted(local_maxima(GRID, values).tolist()) == sorted(
        [_nearest_index((0.0, 10.0)), _nearest_index((5.3, 0.0))]
    )


def test_plateaus_are_not_strict_maxima() -> None:
    assert len(local_maxima(GRID, np.zeros(GRID.n))) == 0
    img = np.zeros((GRID.size, GRID.size))
    img[10:14, 20:23] = 1.0  # flat top: no point is strictly above all neighbours
    img[30, 30] = img[30, 31] = 2.0  # two equal adjacent points: neither is strict
    img[40, 5] = 0.5  # an isolated spike is
    got = local_maxima(GRID, img.ravel())
    assert got.tolist() == [40 * GRID.size + 5]
    assert len(candidate_peaks(GRID, img.ravel(), mask=np.zeros(GRID.n, dtype=bool))) == 0


# offsets (in grid steps) with different sign and size on each axis
OFFSETS = [(0.30, -0.15), (-0.42, 0.08), (0.05, 0.45), (-0.2, -0.37)]


@pytest.mark.parametrize(("fx", "fy"), OFFSETS)
def test_refine_paraboloid_exact(fx: float, fy: float) -> None:
    # parabolic interpolation is exact for a separable quadratic, even anisotropic
    peak = _off_grid_peak(21, 33, fx, fy)
    values = (
        5.0 - 0.7 * (GRID.points[:, 0] - peak[0]) ** 2 - 2.3 * (GRID.points[:, 1] - peak[1]) ** 2
    )
    (idx,) = local_maxima(GRID, values)
    assert idx == _nearest_index(peak)
    np.testing.assert_allclose(refine(GRID, values, idx), peak, atol=1e-9)


@pytest.mark.parametrize(("fx", "fy"), OFFSETS)
def test_refine_gaussian_each_axis_independently(fx: float, fy: float) -> None:
    peak = _off_grid_peak(14, 36, fx, fy)
    values = _gaussians(GRID.points, [peak], sigma=0.9)
    (idx,) = local_maxima(GRID, values)
    est = refine(GRID, values, idx)
    err = np.abs(est - peak) / STEP
    # each axis on its own; reusing the x offset for y would be off by |fx - fy| >= 0.15 steps
    assert err[0] < 0.05, err
    assert err[1] < 0.05, err
    # and refinement is a real improvement over the grid point on both axes
    raw = np.abs(GRID.points[idx] - peak) / STEP
    assert np.all(err < raw)


def test_refine_on_border_keeps_grid_coordinate() -> None:
    # a peak on the left edge: no left neighbour on x, so x stays on the grid; y is refined
    peak = np.array([0.0, _off_grid_peak(0, 20, 0.0, 0.3)[1]])
    values = _gaussians(GRID.points, [peak], sigma=1.0)
    (idx,) = local_maxima(GRID, values)
    est = refine(GRID, values, idx)
    assert est[0] == GRID.xs[0]
    assert abs(est[1] - peak[1]) < 0.05 * STEP[1]


def test_candidate_peaks_mask_filters() -> None:
    a, b = _off_grid_peak(10, 10, 0.2, -0.3), _off_grid_peak(38, 30, -0.1, 0.25)
    values = _gaussians(GRID.points, [a, b], sigma=0.9)
    both = candidate_peaks(GRID, values)
    assert both.shape == (2, 2)
    order = np.argsort(both[:, 0])
    np.testing.assert_allclose(both[order], [a, b], atol=0.05 * STEP[0])
    # mask keeps only the left half of the map
    mask = GRID.points[:, 0] < 5.0
    only_a = candidate_peaks(GRID, values, mask=mask)
    assert only_a.shape == (1, 2)
    np.testing.assert_allclose(only_a[0], a, atol=0.05 * STEP[0])
    none = candidate_peaks(GRID, values, mask=np.zeros(GRID.n, dtype=bool))
    assert none.shape == (0, 2)
    np.testing.assert_allclose(candidate_peaks(GRID, values, mask=np.ones(GRID.n, bool)), both)
