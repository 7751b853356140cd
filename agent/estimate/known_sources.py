"""What the declared sources explain of the estimate, and what they leave.

The detector returns each declared source's exact position, but not its
strength or spread.  Modelling every declared source as an isotropic Gaussian
density of a typical variance, with its weight fitted by non-negative least
squares to the GP mean near the declared positions, leaves a residual field:
the estimate minus what the known sources explain.  A source whose peak
merged into a found neighbour's shows there as a bump of its own, which the
mean alone hides (a single merged peak, or a shoulder within the 1 m that
DIAS ignores around found sources).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls


def known_positions(known) -> np.ndarray:
    """Declared sources (id -> position) as a k x 2 array, in id order."""
    return np.array([known[k] for k in sorted(known)], dtype=float).reshape(-1, 2)


def gaussian_densities(points: np.ndarray, centres: np.ndarray, variance: float) -> np.ndarray:
    """N(q; c_k, variance I) for every point q (rows) and centre c_k (columns)."""
    d2 = np.sum((points[:, None, :] - centres[None, :, :]) ** 2, axis=-1)
    return np.exp(-d2 / (2.0 * variance)) / (2.0 * np.pi * variance)


def fit_weights(
    points: np.ndarray,
    mean: np.ndarray,
    known: np.ndarray,
    variance: float = 0.85,
    fit_radius: float = 0.6,
) -> np.ndarray:
    """Weights w_k >= 0 of the ``known`` sources (k x 2), each w_k N(q; p_k, variance I):
    the least squares fit of ``mean`` (on ``points``) at the points within ``fit_radius``
    of some p_k, where a known source dominates; zero where no point is that near."""
    known = np.asarray(known, dtype=float).reshape(-1, 2)
    if len(known) == 0:
        return np.zeros(0)
    near = np.min(np.sum((points[:, None, :] - known[None]) ** 2, axis=-1), axis=1)
    fit = near <= fit_radius**2
    if not fit.any():
        return np.zeros(len(known))
    weights, _ = nnls(gaussian_densities(points[fit], known, variance), np.asarray(mean)[fit])
    return weights


def explained(
    points: np.ndarray, known: np.ndarray, weights: np.ndarray, variance: float = 0.85
) -> np.ndarray:
    """What the known sources with these ``weights`` contribute at ``points``."""
    known = np.asarray(known, dtype=float).reshape(-1, 2)
    if len(known) == 0:
        return np.zeros(len(points))
    return gaussian_densities(points, known, variance) @ weights


def residual(points: np.ndarray, mean: np.ndarray, known: np.ndarray) -> np.ndarray:
    """``mean`` less what the ``known`` sources explain, with the default model."""
    return mean - explained(points, known, fit_weights(points, mean, known))
