"""Confidence bounds on the model's estimate, the one place they are written.

DIAS tests peaks by a lower bound, GreedyBO, DoSS and GMES pick targets by an
upper bound; the paper spreads by the variance, the authors' code (for DIAS
and GreedyBO) by the standard deviation, so the spread is a choice.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

SPREADS = ("std", "var")


def spread(std: np.ndarray | float, kind: str) -> np.ndarray | float:
    """sigma (``std``) or sigma^2 (``var``)."""
    return std if kind == "std" else np.square(std)


def ucb(mean: np.ndarray, std: np.ndarray, beta: float, kind: str = "std") -> np.ndarray:
    """Upper confidence bound mu + beta * spread."""
    return mean + beta * spread(std, kind)


def lcb(mean: np.ndarray, std: np.ndarray, beta: float, kind: str = "std") -> np.ndarray:
    """Lower confidence bound mu - beta * spread."""
    return mean - beta * spread(std, kind)


def nothing_left(
    points: np.ndarray,
    mean: np.ndarray,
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
    mu + beta sigma must be below ``level``.
    """
    mask = np.asarray(region, dtype=bool).copy()
    for q in np.asarray(known, dtype=float).reshape(-1, 2):
        mask &= np.hypot(*(points - q).T) > radius
    if not mask.any():
        return True
    if len(samples) == 0:
        return False
    gaps, _ = cKDTree(samples).query(points[mask])
    if float(np.max(gaps)) > cover:
        return False
    return float(np.max(ucb(mean[mask], std[mask], beta))) < level
