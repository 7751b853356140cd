"""The baselines' GP: gpytorch's defaults, never trained, on the raw measurements.

The authors' DoSS and GMES scripts fitted a gpytorch exact GP and never
optimised it, so every hyperparameter stayed at its initial softplus(0): a
zero constant mean and a scaled Matern 5/2 with length scale 0.6931 m and output
scale 0.6931, with a likelihood noise of 0.6932.  Their scripts fitted the raw
concentrations (about 0 to 0.2; the line that standardised them is commented
out), so the noise swamps the signal: the mean stays small and UCB is driven
mostly by the variance, a space-filling search (``docs/baselines.md``).

A fixed kernel makes the model cheap to keep up to date exactly.  Shared-data
baselines fit every sample, in canonical order, so each iteration's data set is
the previous one plus a few rows at the end.  The Cholesky factor ``L`` of
``K + noise I`` then grows by a block instead of being recomputed (O(n^2 b)
instead of O(n^3)), and so does ``V = L^-1 k(X, grid)``, which gives the grid
mean and variance without evaluating the 2500 x n kernel again.  Any other
data set (a reordering after a lost message, a different robot) is factorised
from scratch; either way the numbers are those of the exact GP, which
``tests/test_agent/test_untrained_gp.py`` checks against scikit-learn's regressor.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import cholesky, solve_triangular
from scipy.spatial.distance import cdist

from agent.estimate.gp import GaussianProcess, GPSettings

if TYPE_CHECKING:  # sklearn takes 1 s to import: only what fits a GP pays for it
    from sklearn.gaussian_process.kernels import Kernel

SOFTPLUS_0 = 0.6931  # gpytorch's initial length scale and output scale, softplus(0)
GPYTORCH_NOISE = 0.6932  # its initial likelihood noise (softplus(0) plus the 1e-4 floor)
_SQRT5 = float(np.sqrt(5.0))


def untrained_kernel() -> Kernel:
    """The same model as scikit-learn objects (for reference and reporting), all fixed."""
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    return ConstantKernel(SOFTPLUS_0, "fixed") * Matern(SOFTPLUS_0, "fixed", nu=2.5) + WhiteKernel(
        GPYTORCH_NOISE, "fixed"
    )


def matern52(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The latent (noise-free) kernel k(A, B) = c (1 + r + r^2/3) exp(-r), r = sqrt5 d / l."""
    r = cdist(A, B) * (_SQRT5 / SOFTPLUS_0)
    return SOFTPLUS_0 * (1.0 + r + r * r / 3.0) * np.exp(-r)


def matern52_and_grad(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """k(a, b) and d k(a, b) / d a for every a in A and b in B: (len(A), len(B)) and
    (len(A), len(B), 2).

    With r = sqrt5 |a - b| / l, dk/dr = -c r (1 + r) exp(-r) / 3, and
    dr/da = (sqrt5 / l)^2 (a - b) / r, so the 1/r cancels (smooth at a = b).
    """
    diff = A[:, None, :] - B[None, :, :]
    s = _SQRT5 / SOFTPLUS_0
    r = np.hypot(diff[..., 0], diff[..., 1]) * s
    e = np.exp(-r)
    k = SOFTPLUS_0 * (1.0 + r + r * r / 3.0) * e
    return k, (-SOFTPLUS_0 * s * s / 3.0 * (1.0 + r) * e)[..., None] * diff


def noisy_gram(X: np.ndarray, jitter: float) -> np.ndarray:
    """k(X, X) + (noise + jitter) I: the covariance of noisy observations at X."""
    K = matern52(X, X)
    K[np.diag_indices_from(K)] += GPYTORCH_NOISE + jitter
    return K


class UntrainedGP(GaussianProcess):
    """The fixed GP, kept up to date incrementally.

    The standard deviation ``predict`` reports includes the likelihood noise, as
    scikit-learn's does for a kernel with a white-noise term (gpytorch's latent
    variance is that minus the constant 0.6932, so UCB argmaxes agree).
    """

    def __init__(self, settings: GPSettings | None = None) -> None:
        super().__init__(settings, kernel=untrained_kernel())
        self.L = np.empty((0, 0))
        self._z = np.empty(0)  # L^-1 y
        self._P: np.ndarray | None = None  # the cached prediction set (the grid)
        self._Vbuf = np.empty((0, 0))  # rows [:n] hold V = L^-1 k(X, P), with room to grow
        self._q = np.empty(0)  # column sums of V^2

    def fit(self, X: np.ndarray, y: np.ndarray) -> UntrainedGP:
        X = np.asarray(X, dtype=float).reshape(-1, 2)
        y = np.asarray(y, dtype=float).ravel()
        m = len(self.X)
        if not (len(X) >= m and np.array_equal(X[:m], self.X)):
            m = 0
        self._extend(X, m)
        self.y = y
        self._z = self.solve(self.y)
        self._fits += 1
        return self

    def _extend(self, X: np.ndarray, m: int) -> None:
        """Grow the factor (and the cached V) from the first ``m`` rows of X to all of them."""
        new = X[m:]
        K22 = noisy_gram(new, self.settings.jitter)
        if m == 0:
            self.L = cholesky(K22, lower=True, check_finite=False) if len(X) else K22
            if self._P is not None:
                self._cache(X, self._P)
        elif len(new):
            S = solve_triangular(self.L, matern52(self.X, new), lower=True, check_finite=False)
            L22 = cholesky(K22 - S.T @ S, lower=True, check_finite=False)
            L = np.zeros((len(X), len(X)))
            L[:m, :m] = self.L
            L[m:, :m] = S.T
            L[m:, m:] = L22
            self.L = L
            if self._P is not None:
                P = np.asarray(self._P, dtype=float).reshape(-1, 2)
                Vn = solve_triangular(
                    L22, matern52(new, P) - S.T @ self._Vbuf[:m], lower=True, check_finite=False
                )
                if len(X) > len(self._Vbuf):
                    grown = np.empty((2 * len(X), self._Vbuf.shape[1]))
                    grown[:m] = self._Vbuf[:m]
                    self._Vbuf = grown
                self._Vbuf[m : len(X)] = Vn
                self._q = self._q + np.einsum("ij,ij->j", Vn, Vn)
        self.X = X

    def _cache(self, X: np.ndarray, P: np.ndarray) -> None:
        """Whiten the prediction set P against all of X and keep it (with room for 2n rows)."""
        W = self.solve(matern52(X, np.asarray(P, dtype=float).reshape(-1, 2)))
        self._Vbuf = np.empty((2 * len(X), W.shape[1]))
        self._Vbuf[: len(X)] = W
        self._P, self._q = P, np.einsum("ij,ij->j", W, W)

    def solve(self, B: np.ndarray) -> np.ndarray:
        """L^-1 B: the whitened cross-covariance of the data with the columns of B."""
        return solve_triangular(self.L, B, lower=True, check_finite=False)

    def _whitened(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """L^-1 k(X, P) and its column sums of squares; a large P (the grid, passed as the
        same array every time) is cached, so later fits only add rows to it."""
        if P is not self._P and len(P) > 256:
            self._cache(self.X, P)
        if P is self._P:
            return self._Vbuf[: len(self.X)], self._q
        W = self.solve(matern52(self.X, np.asarray(P, dtype=float).reshape(-1, 2)))
        return W, np.einsum("ij,ij->j", W, W)

    def predict(self, P: np.ndarray, return_std: bool = False):
        W, q = self._whitened(P)
        mean = W.T @ self._z
        if not return_std:
            return mean
        var = np.maximum(SOFTPLUS_0 + GPYTORCH_NOISE - q, 0.0)
        return mean, np.sqrt(var)
