"""Candidate sources: strict local maxima of the GP mean on the grid.

Each maximum is refined to sub-grid precision by fitting a parabola through
it and its two neighbours along each axis.  The authors' refinement reused
the x offset for y; here each axis has its own offset.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.ndimage import maximum_filter

from agent.estimate.grid import Grid


def local_maxima(grid: Grid, values: np.ndarray) -> np.ndarray:
    """Flat indices of grid points strictly greater than all 8 neighbours."""
    img = grid.as_image(values)
    padded = np.pad(img, 1, mode="constant", constant_values=-np.inf)
    centre = padded[1:-1, 1:-1]
    is_max = np.ones_like(centre, dtype=bool)
    s = grid.size
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx or dy:
                is_max &= centre > padded[1 + dy : 1 + dy + s, 1 + dx : 1 + dx + s]
    return np.flatnonzero(is_max.ravel())


def _parabola_offset(left: float, mid: float, right: float) -> float:
    """Vertex offset (in grid steps) of the parabola through three equally spaced values."""
    curvature = left - 2.0 * mid + right
    if not np.isfinite(curvature) or curvature >= 0.0:
        return 0.0
    return float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5))


def refine(grid: Grid, values: np.ndarray, index: int) -> np.ndarray:
    """Sub-grid position of the maximum at flat ``index``, refined per axis."""
    img = grid.as_image(values)
    iy, ix = divmod(int(index), grid.size)
    step = grid.extent / (grid.size - 1)
    offset = np.zeros(2)
    if 0 < ix < grid.size - 1:
        offset[0] = _parabola_offset(img[iy, ix - 1], img[iy, ix], img[iy, ix + 1])
    if 0 < iy < grid.size - 1:
        offset[1] = _parabola_offset(img[iy - 1, ix], img[iy, ix], img[iy + 1, ix])
    return grid.points[index] + offset * step


def candidate_peaks(grid: Grid, mean: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Refined positions (k, 2) of the strict local maxima of ``mean`` inside ``mask``."""
    idx = local_maxima(grid, mean)
    if mask is not None:
        idx = idx[mask[idx]]
    if len(idx) == 0:
        return np.empty((0, 2))
    return np.array([refine(grid, mean, i) for i in idx])


def authors_peaks(
    grid: Grid,
    mean: np.ndarray,
    mask: np.ndarray,
    predict: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """The DIAS authors' candidates, kept to reproduce their runs: strict maxima at interior
    grid points only, each refined by evaluating the model on a 50 x 50 window of 0.4 m
    and taking the window's first local maximum in row-major order.  Their window starts
    at (ix - 1, iy - 1) grid steps of extent/size (not extent/(size - 1)), and the refined
    point reuses the x index for y: both kept, as they ran it."""
    s = grid.size
    idx = local_maxima(grid, mean)
    iy, ix = np.divmod(idx, s)
    idx = idx[(ix > 0) & (ix < s - 1) & (iy > 0) & (iy < s - 1) & mask[idx]]
    coarse = grid.extent / s
    offsets = np.arange(50)[:, None] * (grid.extent / (s - 1)) / 25
    out = []
    for k in idx:
        ky, kx = divmod(int(k), s)
        corner = grid.origin + coarse * np.array([kx - 1, ky - 1])
        wx, wy = np.meshgrid(corner[0] + offsets[:, 0], corner[1] + offsets[:, 1])
        img = np.asarray(predict(np.column_stack([wx.ravel(), wy.ravel()]))).reshape(50, 50)
        _, jx = np.argwhere(maximum_filter(img, size=3, mode="reflect") == img)[0]  # y: unused
        out.append(corner + coarse / 25 * np.array([jx, jx]))
    return np.array(out).reshape(-1, 2)
