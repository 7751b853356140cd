"""Confidence bounds on the model's estimate, the one place they are written.

DIAS tests peaks by a lower bound, GreedyBO, DoSS and GMES pick targets by an
upper bound; the paper spreads by the variance, the authors' code (for DIAS
and GreedyBO) by the standard deviation, so the spread is a choice.
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
from scipy.spatial import cKDTree

Spread = Literal["std", "var"]
"""sigma (``std``) or sigma^2 (``var``): the spread that scales beta."""
SPREADS = get_args(Spread)


def spread(std: np.ndarray | float, kind: Spread) -> np.ndarray | float:
    """sigma (``std``) or sigma^2 (``var``)."""
    return std if kind == "std" else np.square(std)


def ucb(mean: np.ndarray, std: np.ndarray, beta: float, kind: Spread = "std") -> np.ndarray:
    """Upper confidence bound mu + beta * spread."""
    return mean + beta * spread(std, kind)


def lcb(mean: np.ndarray, std: np.ndarray, beta: float, kind: Spread = "std") -> np.ndarray:
    """Lower confidence bound mu - beta * spread."""
    return mean - beta * spread(std, kind)


def beyond(points: np.ndarray, region: np.ndarray, known: np.ndarray, radius: float) -> np.ndarray:
    """The points of ``region`` (a mask) farther than ``radius`` from every known source."""
    mask = np.asarray(region, dtype=bool).copy()
    for q in np.asarray(known, dtype=float).reshape(-1, 2):
        mask &= np.hypot(*(points - q).T) > radius
    return mask


def gaps(points: np.ndarray, mask: np.ndarray, samples: np.ndarray, cover: float) -> np.ndarray:
    """The points of ``mask`` farther than ``cover`` from every sample."""
    out = np.asarray(mask, dtype=bool).copy()
    if len(samples) and out.any():
        out[out] = cKDTree(samples).query(points[out])[0] > cover
    return out


def nothing_left(
    points: np.ndarray,
    residual: np.ndarray,
    std: np.ndarray,
    region: np.ndarray,
    known: np.ndarray,
    samples: np.ndarray,
    beta: float,
    level: float,
    radius: float,
    cover: float,
) -> bool:
    """Whether no undiscovered source can remain in ``region`` (a mask of ``points``).

    Every point of it farther than ``radius`` from the ``known`` source positions must be
    within ``cover`` of a sample (a model fitted to few samples is confident where it has
    seen nothing, so its bound alone proves little), and there the upper confidence bound
    of the ``residual`` (the mean less what the known sources explain), residual + beta
    sigma, must be below ``level``.
    """
    mask = beyond(points, region, known, radius)
    if not mask.any():
        return True
    if gaps(points, mask, samples, cover).any():
        return False
    return float(np.max(ucb(residual[mask], std[mask], beta))) < level
