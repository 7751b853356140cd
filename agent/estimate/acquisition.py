"""Confidence bounds on the model's estimate, the one place they are written.

DIAS tests peaks by a lower bound, GreedyBO, DoSS and GMES pick targets by an
upper bound; the paper spreads by the variance, the authors' code (for DIAS
and GreedyBO) by the standard deviation, so the spread is a choice.
"""

from __future__ import annotations

import numpy as np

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
