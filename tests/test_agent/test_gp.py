"""Tests for the Gaussian-process field estimate.

Every check compares against an independent reference: scikit-learn's
``GaussianProcessRegressor`` (predictions, marginal likelihood and its
gradient, and its own multi-start optimiser), or a closed form.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from paths import DATA
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor

from agent.estimate.gp import GaussianProcess, GPSettings


def _smooth(X: np.ndarray) -> np.ndarray:
    """A smooth field on the 10 m map, amplitude ~0.3."""
    return 0.2 * np.sin(0.6 * X[:, 0]) * np.cos(0.4 * X[:, 1]) + 0.1 * np.exp(
        -((X[:, 0] - 6.0) ** 2 + (X[:, 1] - 3.0) ** 2) / 4.0
    )


def _two_gaussians(X: np.ndarray) -> np.ndarray:
    g1 = np.exp(-((X[:, 0] - 2.5) ** 2 + (X[:, 1] - 7.0) ** 2) / (2 * 1.0**2))
    g2 = 0.7 * np.exp(-((X[:, 0] - 7.0) ** 2 + (X[:, 1] - 3.0) ** 2) / (2 * 1.3**2))
    return 0.3 * (g1 + g2)


def _data(n: int, seed: int, field=_smooth, noise: float = 3e-3):
    rng = np.random.default_rng(seed)
    X = rng.uniform(0.0, 10.0, (n, 2))
    y = field(X) + noise * rng.standard_normal(n)
    return X, y


def _sklearn_at(gp: GaussianProcess) -> GaussianProcessRegressor:
    """scikit-learn's regressor at exactly the GP's current hyperparameters."""
    return GaussianProcessRegressor(kernel=gp.kernel, optimizer=None, alpha=gp.settings.jitter).fit(
        gp.X, gp.y
    )


@pytest.mark.parametrize("n", [5, 40, 150])
def test_predictions_match_sklearn_at_fitted_hyperparameters(n: int) -> None:
    X, y = _data(n, seed=n)
    gp = GaussianProcess().fit(X, y)
    P = np.random.default_rng(100 + n).uniform(-1.0, 11.0, (300, 2))
    mean, std = gp.predict(P, return_std=True)
    ref_mean, ref_std = _sklearn_at(gp).predict(P, return_std=True)
    np.testing.assert_allclose(mean, ref_mean, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(std, ref_std, rtol=1e-8, atol=1e-10)
    # mean-only call gives the same mean
    np.testing.assert_allclose(gp.predict(P), ref_mean, rtol=1e-8, atol=1e-10)


def test_nlml_value_and_gradient_match_sklearn() -> None:
    X, y = _data(40, seed=7)
    gp = GaussianProcess().fit(X, y)
    ref = _sklearn_at(gp)
    lo, hi = gp.kernel.bounds.T
    rng = np.random.default_rng(3)
    thetas = [gp.kernel.theta, lo, hi, 0.5 * (lo + hi)]
    thetas += [rng.uniform(lo, hi) for _ in range(5)]
    for theta in thetas:
        value, grad = gp._nlml(np.array(theta))
        ref_lml, ref_grad = ref.log_marginal_likelihood(np.array(theta), eval_gradient=True)
        np.testing.assert_allclose(value, -ref_lml, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(grad, -ref_grad, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("seed", [11, 12])
def test_fit_reaches_sklearn_multistart_optimum(seed: int) -> None:
    X, y = _data(60, seed=seed, field=_two_gaussians)
    gp = GaussianProcess().fit(X, y)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        ref = GaussianProcessRegressor(
            kernel=GaussianProcess().kernel,
            alpha=gp.settings.jitter,
            n_restarts_optimizer=5,
            random_state=0,
        ).fit(X, y)
    ref_lml = ref.log_marginal_likelihood_value_
    # our LML evaluated by sklearn at our optimum (independent evaluation)
    ours = ref.log_marginal_likelihood(gp.kernel.theta)
    assert ours >= ref_lml - 1e-3 * abs(ref_lml)
    # the reported value is the LML at the fitted theta
    assert gp.log_marginal_likelihood == pytest.approx(ours, rel=1e-8, abs=1e-8)
    ell = gp.kernel.get_params()["k1__k2__length_scale"]
    assert 0.5 - 1e-9 <= ell <= 2.0 + 1e-9


def test_single_point_closed_form() -> None:
    s = GPSettings()
    gp = GaussianProcess(s)
    x0, y0 = np.array([[3.0, 4.0]]), np.array([0.25])
    gp.fit(x0, y0)
    # one point: no hyperparameter fit, the prior kernel is used
    c, noise = s.signal_variance, s.noise_variance
    mean_at_x0, std_at_x0 = gp.predict(x0, return_std=True)
    assert mean_at_x0[0] == pytest.approx(c / (c + noise + s.jitter) * y0[0], rel=1e-12)
    # posterior variance at the point: c + n - c^2 / (c + n + jitter)
    assert std_at_x0[0] ** 2 == pytest.approx(c + noise - c**2 / (c + noise + s.jitter), rel=1e-6)
    far = np.array([[1e3, -1e3], [50.0, 50.0]])
    mean_far, std_far = gp.predict(far, return_std=True)
    np.testing.assert_allclose(mean_far, 0.0, atol=1e-14)
    np.testing.assert_allclose(std_far, np.sqrt(c + noise), rtol=1e-12)
    # at an intermediate distance the mean is the RBF-weighted closed form
    p = np.array([[4.0, 4.0]])
    k = c * np.exp(-0.5 * 1.0**2 / s.length_scale**2)
    assert gp.predict(p)[0] == pytest.approx(k / (c + noise + s.jitter) * y0[0], rel=1e-12)


def test_no_data_is_the_prior() -> None:
    s = GPSettings()
    gp = GaussianProcess(s)
    mean, std = gp.predict(np.array([[1.0, 2.0], [5.0, 5.0]]), return_std=True)
    np.testing.assert_array_equal(mean, 0.0)
    np.testing.assert_allclose(std, np.sqrt(s.signal_variance + s.noise_variance))


def test_warm_start_converges_to_fresh_fit() -> None:
    """Incremental (warm-started) fits end at the same optimum as a fresh fit.

    This is about optimisation convergence: the warm start must not leave the
    hyperparameters (and therefore the estimate) stuck away from the optimum
    that a cold, multi-start fit on the full data reaches.
    """
    X, y = _data(80, seed=5, field=_two_gaussians)
    warm = GaussianProcess()
    for n in range(10, 81, 5):
        warm.fit(X[:n], y[:n])
    fresh = GaussianProcess().fit(X, y)
    grid = np.stack(np.meshgrid(np.linspace(0, 10, 40), np.linspace(0, 10, 40)), -1).reshape(-1, 2)
    m_warm, m_fresh = warm.predict(grid), fresh.predict(grid)
    scale = np.abs(_two_gaussians(grid)).max()
    assert np.abs(m_warm - m_fresh).max() < 1e-3 * scale
    assert warm.log_marginal_likelihood == pytest.approx(fresh.log_marginal_likelihood, rel=1e-4)


def test_starts_that_reach_the_same_optimum_do_not_choose_by_their_last_bits(monkeypatch):
    """A robot's 10th fit (a multi-start) on hard4 trial 1 (tests/data/gp-multistart.npz),
    its first value nudged by 0..11 units in the last place: the four starts reach one
    optimum, NLMLs equal to 1e-10, and the fit keeps the earliest, so the hyperparameters
    agree to 1e-9.  Choosing by a strict minimum made them differ by 2.8e-6, and a robot's
    target by 1e-7 m (docs/reproducibility.md)."""
    import agent.estimate.gp as gp_module

    data = np.load(DATA / "gp-multistart.npz")

    def spread() -> float:
        found = []
        for k in range(12):
            y = data["y"].copy()
            y[0] += k * np.spacing(y[0])
            gp = GaussianProcess()
            gp.kernel = gp.kernel.clone_with_theta(data["theta"])
            gp._fits = gp.settings.restart_every  # a fit with every start
            found.append(gp.fit(data["X"], y).kernel.theta)
        return float(np.ptp(np.array(found), axis=0).max())

    assert spread() < 1e-9
    monkeypatch.setattr(gp_module, "SAME_THETA", -1.0)  # the strict minimum, as before
    assert spread() > 1e-7  # the premise: the starts' last bits did decide
