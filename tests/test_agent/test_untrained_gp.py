"""The baselines' untrained GP equals scikit-learn's regressor, however it was grown."""

from __future__ import annotations

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern

from agent.estimate.untrained_gp import (
    SOFTPLUS_0,
    UntrainedGP,
    matern52,
    matern52_and_grad,
    untrained_kernel,
)


def _data(n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.uniform(0, 10, (n, 2))
    y = 0.2 * np.exp(-np.sum((X - 5) ** 2, axis=1)) + 0.01 * rng.standard_normal(n)
    return X, y


def _reference(X: np.ndarray, y: np.ndarray) -> GaussianProcessRegressor:
    return GaussianProcessRegressor(kernel=untrained_kernel(), alpha=1e-10, optimizer=None).fit(
        X, y
    )


def test_kernel_and_its_gradient_match_scikit_learn_and_finite_differences() -> None:
    X, _ = _data(30)
    ref = ConstantKernel(SOFTPLUS_0, "fixed") * Matern(SOFTPLUS_0, "fixed", nu=2.5)
    np.testing.assert_allclose(matern52(X[:7], X), ref(X[:7], X), rtol=1e-12, atol=1e-15)
    h = 1e-6
    k, grad = matern52_and_grad(X[:4], X)
    np.testing.assert_allclose(k, ref(X[:4], X), rtol=1e-12, atol=1e-15)
    for d in range(2):
        e = np.zeros(2)
        e[d] = h
        fd = (matern52(X[:4] + e, X) - matern52(X[:4] - e, X)) / (2 * h)
        np.testing.assert_allclose(grad[..., d], fd, atol=1e-8)


def test_grown_factor_predicts_as_a_fresh_fit_and_as_scikit_learn() -> None:
    X, y = _data(70)
    grid = np.column_stack([g.ravel() for g in np.meshgrid(*[np.linspace(0, 10, 30)] * 2)])
    gp = UntrainedGP()
    for n in range(1, 71, 3):  # grown a few rows at a time, the grid cached throughout
        gp.fit(X[:n], y[:n])
        gp.predict(grid, return_std=True)
    gp.fit(X, y)
    mean, sd = gp.predict(grid, return_std=True)
    ref_mu, ref_sd = _reference(X, y).predict(grid, return_std=True)
    np.testing.assert_allclose(mean, ref_mu, atol=1e-12)
    np.testing.assert_allclose(sd, ref_sd, atol=1e-12)
    few = grid[:5].copy()  # a small set, not cached
    np.testing.assert_allclose(gp.predict(few), ref_mu[:5], atol=1e-12)
    shuffled = UntrainedGP().fit(X, y)  # a data set that is not an extension: refactorised
    shuffled.predict(grid)
    shuffled.fit(X[::-1], y[::-1])
    np.testing.assert_allclose(shuffled.predict(grid), ref_mu, atol=1e-12)
    assert gp.kernel.get_params()["k1__k2__length_scale"] == SOFTPLUS_0  # never optimised


def test_no_data_gives_the_prior() -> None:
    mean, sd = UntrainedGP().predict(np.array([[1.0, 2.0], [3.0, 4.0]]), return_std=True)
    np.testing.assert_array_equal(mean, 0.0)
    np.testing.assert_allclose(sd, np.sqrt(SOFTPLUS_0 + 0.6932))
