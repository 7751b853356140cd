"""Cosine Fourier basis for ergodic coverage on the unit square.

``f_k(x) = cos(k1 pi x1 / L1) cos(k2 pi x2 / L2) / h_k`` for ``k`` in
``{0..K-1}^2``.  With ``h_k = sqrt(L1 L2) * (1, 1/sqrt 2, 1/2)`` for zero, one
or two non-zero indices the basis is orthonormal on the map (Mathew and
Mezic 2011).  The authors' code skipped ``h_k``; ``normalise=False`` keeps
that behaviour for comparison, ``True`` (the default) is the standard basis.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal, get_args

import numpy as np

Weights = Literal["paper", "authors"]
"""The metric weights lambda_k: the paper's Sobolev weights or the authors' exponential."""
WEIGHTS = get_args(Weights)


@dataclass(frozen=True)
class CosineBasis:
    """The first ``modes`` x ``modes`` cosine modes on ``[0, L1] x [0, L2]``."""

    modes: int = 10
    lengths: tuple[float, float] = (1.0, 1.0)
    normalise: bool = True

    @cached_property
    def k(self) -> np.ndarray:
        """Mode indices, shape (modes**2, 2), k1 varying slowest."""
        k1, k2 = np.meshgrid(np.arange(self.modes), np.arange(self.modes), indexing="ij")
        return np.column_stack([k1.ravel(), k2.ravel()]).astype(float)

    @cached_property
    def _omega(self) -> np.ndarray:
        return self.k * np.pi / np.asarray(self.lengths)

    @cached_property
    def h(self) -> np.ndarray:
        """Normalisers h_k (all ones when normalisation is off)."""
        if not self.normalise:
            return np.ones(len(self.k))
        nonzero = (self.k > 0).sum(axis=1)
        return np.sqrt(self.lengths[0] * self.lengths[1]) * np.array([1.0, 2**-0.5, 0.5])[nonzero]

    def weights(self, kind: Weights = "paper") -> np.ndarray:
        """Metric weights lambda_k for coefficients taken in this basis.

        ``paper``: the Sobolev weights (1 + |k|^2)^(-3/2) of the paper.
        ``authors``: the authors' exp(-0.8 |k|), which they applied to the
        *unnormalised* cosines.  Since an unnormalised coefficient is
        ``h_k`` times a normalised one, their metric equals this basis's
        metric with weights exp(-0.8 |k|) * (h_k / h_0)^2, which is what is
        returned, so their controller is reproduced exactly on a basis that
        is orthonormal.
        """
        norm = np.linalg.norm(self.k, axis=1)
        if kind == "paper":
            return (1.0 + norm**2) ** -1.5
        if kind == "authors":
            return np.exp(-0.8 * norm) * (self.h / self.h[0]) ** 2
        raise ValueError(f"unknown lambda_k kind {kind!r} (use 'paper' or 'authors')")

    def values(self, x: np.ndarray) -> np.ndarray:
        """f_k at points x (n, 2) -> (n, modes**2)."""
        x = np.atleast_2d(x)
        c1 = np.cos(x[:, None, 0] * self._omega[None, :, 0])
        c2 = np.cos(x[:, None, 1] * self._omega[None, :, 1])
        return c1 * c2 / self.h

    def gradients(self, x: np.ndarray) -> np.ndarray:
        """d f_k / dx at points x (n, 2) -> (n, modes**2, 2)."""
        x = np.atleast_2d(x)
        a1 = x[:, None, 0] * self._omega[None, :, 0]
        a2 = x[:, None, 1] * self._omega[None, :, 1]
        g1 = -self._omega[None, :, 0] * np.sin(a1) * np.cos(a2)
        g2 = -self._omega[None, :, 1] * np.cos(a1) * np.sin(a2)
        return np.stack([g1, g2], axis=-1) / self.h[None, :, None]


def density_coefficients(density: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Fourier coefficients of a density sampled at points whose basis values are ``values``
    (``basis.values(points)``); normalised to sum 1, a zero density counts as uniform."""
    p = np.asarray(density, dtype=float)
    total = p.sum()
    p = p / total if total > 0 else np.full(len(p), 1.0 / len(p))
    return p @ values
