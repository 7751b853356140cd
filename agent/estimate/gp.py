"""Gaussian-process estimate of the field, fitted by maximum marginal likelihood.

The model is the paper's: ``sigma_f^2 * RBF(l) + white noise`` with the
hyperparameters ``(sigma_f, l, sigma_n)`` chosen by maximising the log marginal
likelihood (Eq. 3).  The kernel objects are scikit-learn's, so the model is
exactly the one ``GaussianProcessRegressor`` would build; the fitting loop is
ours because the authors' way (ten random restarts, every iteration) costs
hundreds of milliseconds a step.

How it stays correct while being fast:

* **Warm start.**  The data set grows by a few points per iteration, so the
  optimum moves little.  Each fit starts L-BFGS-B from the previous optimum,
  using the analytic gradient, and converges in a handful of evaluations.
* **Periodic multi-start.**  Every ``restart_every`` fits (and on the first
  fit) the optimiser also starts from a fixed set of length scales spanning
  the bounds and keeps the best, so a warm start cannot trap the model in a
  local optimum for long.  The starts are deterministic, so a fit is a pure
  function of the data; starts that reach the same optimum (``SAME_OPTIMUM``)
  keep the earliest, so the choice does not hang on the last bits.
* **One factorisation per fit.**  After the fit the Cholesky factor is turned
  into an explicit inverse once, so predicting the mean and the variance on
  the 2500 grid points is two matrix products instead of a triangular solve
  with 2500 right-hand sides.

The predictions agree with scikit-learn's ``GaussianProcessRegressor`` at the
same hyperparameters to round-off; ``tests/test_agent/test_gp.py`` checks that.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from scipy.linalg import cho_solve, cholesky, solve_triangular
from scipy.linalg.lapack import dpotrf as _potrf
from scipy.linalg.lapack import dpotri as _potri
from scipy.optimize import minimize
from scipy.spatial.distance import cdist

from agent.params import non_negative, positive, whole

if TYPE_CHECKING:  # sklearn takes 1 s to import: only what fits a GP pays for it
    from sklearn.gaussian_process.kernels import Kernel

_LOG_2PI = float(np.log(2.0 * np.pi))
SAME_OPTIMUM = 1e-8
SAME_THETA = 1e-3
"""Two starts found the same optimum when their log-hyperparameters agree to SAME_THETA and
their NLML to SAME_OPTIMUM (relative; L-BFGS-B's own tolerance is factr 1e7 x eps =
2.2e-9): the earlier is kept.  A strict minimum chose among them by their last bits, and so
turned a last-bit difference in the data into a 1e-6 change of the hyperparameters
(bench/knife_edges.py).  Different optima are still chosen between by their NLML."""


@dataclass(frozen=True)
class GPSettings:
    """Hyperparameter model and fitting budget.

    The length-scale and signal bounds are the authors'; the noise bound is not:
    they kept scikit-learn's lower bound of 1e-5, this allows 1e-8 (docs/algorithm.md).
    """

    meanings: ClassVar[dict[str, str]] = {
        "length_scale": "the RBF length scale's start (m)",
        "length_scale_bounds": "its bounds lo,hi (m)",
        "signal_variance": "the signal variance's start",
        "signal_variance_bounds": "its bounds lo,hi",
        "noise_variance": "the noise variance's start",
        "noise_variance_bounds": "its bounds lo,hi",
        "jitter": "added to the kernel's diagonal for a stable factorisation",
        "max_iter": "L-BFGS-B iterations per start",
        "restart_every": "every n-th fit also starts from restart_length_scales",
        "restart_length_scales": "those starts' length scales (m)",
        "max_samples": "past this many samples, fit the nearest (0: all)",
        "warm_start": "start each fit from the last optimum (the authors refit afresh)",
        "random_restarts": "extra random starts per fit (the authors' n_restarts_optimizer)",
    }

    length_scale: float = 1.0
    length_scale_bounds: tuple[float, float] = (0.5, 2.0)
    signal_variance: float = 0.01
    signal_variance_bounds: tuple[float, float] = (1e-5, 1e1)
    noise_variance: float = 1e-5
    noise_variance_bounds: tuple[float, float] = (1e-8, 1e-2)
    jitter: float = 1e-10
    max_iter: int = 30
    restart_every: int = 10
    restart_length_scales: tuple[float, ...] = (0.5, 1.0, 2.0)
    max_samples: int = 300  # 0: no cap (see agent.brain.Brain.estimate)
    warm_start: bool = True  # start each fit from the last optimum (the authors refit afresh)
    random_restarts: int = 0  # extra starts drawn per fit (the authors' n_restarts_optimizer)

    def __post_init__(self) -> None:
        positive("gp", length_scale=self.length_scale, signal_variance=self.signal_variance)
        positive("gp", noise_variance=self.noise_variance)
        non_negative("gp", jitter=self.jitter)
        whole("gp", 1, max_iter=self.max_iter, restart_every=self.restart_every)
        whole("gp", 0, max_samples=self.max_samples)
        whole("gp", 0, 20, random_restarts=self.random_restarts)
        for name in ("length_scale_bounds", "signal_variance_bounds", "noise_variance_bounds"):
            bounds = getattr(self, name)
            if len(bounds) != 2:
                raise ValueError(f"gp: {name} must be two numbers lo,hi, got {bounds!r}")
            positive("gp", **{f"{name} lo": bounds[0], f"{name} hi": bounds[1]})
            if not bounds[0] < bounds[1]:
                raise ValueError(f"gp: {name} must have lo < hi, got {bounds!r}")
        for ell in self.restart_length_scales:
            positive("gp", restart_length_scales=ell)


def make_kernel(s: GPSettings) -> Kernel:
    """The paper's kernel as scikit-learn objects."""
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    return ConstantKernel(s.signal_variance, s.signal_variance_bounds) * RBF(
        s.length_scale, s.length_scale_bounds
    ) + WhiteKernel(s.noise_variance, s.noise_variance_bounds)


class GaussianProcess:
    """A GP regressor on 2-D points with warm-started marginal-likelihood fits."""

    def __init__(self, settings: GPSettings | None = None, kernel: Kernel | None = None) -> None:
        """``kernel`` replaces the paper's; one with only fixed hyperparameters is never
        optimised (a baseline's untrained GP), and ``_nlml`` is then never called."""
        self.settings = settings or GPSettings()
        self.kernel: Kernel = make_kernel(self.settings) if kernel is None else kernel
        self._fits = 0
        self.X = np.empty((0, 2))
        self.y = np.empty(0)
        self._alpha = np.empty(0)
        self._kinv = np.empty((0, 0))
        self.log_marginal_likelihood = float("nan")

    # -- fitting -----------------------------------------------------------------
    def _nlml(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        """Negative log marginal likelihood and its gradient in log-hyperparameters.

        This is scikit-learn's ``log_marginal_likelihood`` specialised to the
        kernel ``C * RBF + White`` (theta = log of constant, length scale and
        noise), reusing the pairwise distances of the fit; ``tests/test_agent/test_gp.py``
        checks value and gradient against scikit-learn's own.
        """
        c, ell, s = np.exp(theta)
        E = np.exp(self._sqdist * (-0.5 / ell**2))
        cE = c * E
        K = cE.copy()
        K[np.diag_indices_from(K)] += s + self.settings.jitter
        L, info = _potrf(K, lower=1, clean=1, overwrite_a=1)
        if info != 0:
            return 1e25, np.zeros_like(theta)
        alpha = cho_solve((L, True), self.y, check_finite=False)
        kinv, _ = _potri(L, lower=1)
        kinv = np.tril(kinv) + np.tril(kinv, -1).T
        lml = (
            -0.5 * float(self.y @ alpha)
            - float(np.log(np.diag(L)).sum())
            - 0.5 * len(self.y) * _LOG_2PI
        )
        inner = np.outer(alpha, alpha)
        inner -= kinv
        ic = inner * cE
        grad = 0.5 * np.array([ic.sum(), (ic * self._sqdist).sum() / ell**2, s * np.trace(inner)])
        return -lml, -grad

    def _optimise(self, theta0: np.ndarray) -> tuple[np.ndarray, float]:
        res = minimize(
            self._nlml,
            theta0,
            jac=True,
            method="L-BFGS-B",
            bounds=self.kernel.bounds,
            options={"maxiter": self.settings.max_iter},
        )
        return np.asarray(res.x), float(res.fun)

    def fit(self, X: np.ndarray, y: np.ndarray) -> GaussianProcess:
        """Fit hyperparameters to (X, y) starting from the previous optimum, then factorise."""
        self.X = np.asarray(X, dtype=float).reshape(-1, 2)
        self.y = np.asarray(y, dtype=float).ravel()
        if len(self.y) >= 2 and self.kernel.n_dims > 0:
            self._sqdist = cdist(self.X, self.X, "sqeuclidean")
            s = self.settings
            starts = [self.kernel.theta if s.warm_start else make_kernel(s).theta]
            if s.warm_start and self._fits % s.restart_every == 0:
                base = make_kernel(self.settings)
                for ell in self.settings.restart_length_scales:
                    starts.append(
                        base.clone_with_theta(base.theta).set_params(k1__k2__length_scale=ell).theta
                    )
            if s.random_restarts:  # log-uniform in the bounds, as scikit-learn draws them
                rng = np.random.default_rng([self._fits])
                lo, hi = self.kernel.bounds.T
                starts.extend(rng.uniform(lo, hi, size=(s.random_restarts, len(lo))))
            best_theta, best = starts[0], np.inf
            for theta0 in starts:
                theta, value = self._optimise(np.clip(theta0, *self.kernel.bounds.T))
                same = np.max(np.abs(theta - best_theta)) < SAME_THETA and value > best - (
                    SAME_OPTIMUM * max(1.0, abs(best))
                )
                if value < best and not same:
                    best_theta, best = theta, value
            self.kernel = self.kernel.clone_with_theta(best_theta)
            self.log_marginal_likelihood = -best
        self._fits += 1
        self._factorise()
        return self

    def _factorise(self) -> None:
        K = self.kernel(self.X)
        K[np.diag_indices_from(K)] += self.settings.jitter
        L = cholesky(K, lower=True, check_finite=False)
        self._alpha = cho_solve((L, True), self.y, check_finite=False)
        linv = solve_triangular(L, np.eye(len(self.y)), lower=True, check_finite=False)
        self._kinv = linv.T @ linv

    # -- prediction --------------------------------------------------------------
    def predict(self, P: np.ndarray, return_std: bool = False):
        """Posterior mean (and standard deviation) at points P, as scikit-learn defines them."""
        P = np.asarray(P, dtype=float).reshape(-1, 2)
        if len(self.y) == 0:
            mean = np.zeros(len(P))
            return (mean, np.sqrt(self.kernel.diag(P))) if return_std else mean
        k_star = self.kernel(P, self.X)
        mean = k_star @ self._alpha
        if not return_std:
            return mean
        var = self.kernel.diag(P) - np.einsum("ij,ij->i", k_star @ self._kinv, k_star)
        return mean, np.sqrt(np.maximum(var, 0.0))
