"""GMES: the information objective against scikit-learn, its gradient, Adam, and the plug-in."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern

from agent.estimate.untrained_gp import GPYTORCH_NOISE, SOFTPLUS_0, UntrainedGP
from agent.policies import make_policy
from agent.policies.dias import DiasPolicy
from agent.policies.gmes import GmesSeeker, GmesSettings, Information, adam_ascent, batch_search
from dias.sim import simulate
from fieldsim import paper_trial


def _gp(n: int) -> UntrainedGP:
    rng = np.random.default_rng(4)
    X = rng.uniform(0, 10, (n, 2))
    return UntrainedGP().fit(X, 0.2 * np.exp(-np.sum((X - 4) ** 2, axis=1)))


def test_information_equals_the_posterior_covariance_formula() -> None:
    gp = _gp(60)
    A = np.array([[3.0, 3.5], [4.2, 4.0], [6.0, 2.0]])
    x_star = np.array([4.0, 4.0])
    value, _ = Information(gp.X, x_star, 0.01, 10**6, A)(A)
    latent = ConstantKernel(SOFTPLUS_0, "fixed") * Matern(SOFTPLUS_0, "fixed", nu=2.5)
    ref = GaussianProcessRegressor(latent, alpha=GPYTORCH_NOISE + 1e-10, optimizer=None)
    _, cov = ref.fit(gp.X, gp.y).predict(np.vstack([A, x_star]), return_cov=True)
    c, C = cov[:3, 3], cov[:3, :3]
    assert np.isclose(value, c @ np.linalg.solve(C + 0.01 * np.eye(3), c), rtol=1e-10)


def test_information_gradient_matches_finite_differences() -> None:
    gp = _gp(80)
    A = np.array([[3.1, 4.0], [5.0, 5.2], [4.4, 3.3]])
    f = Information(gp.X, np.array([4.5, 4.5]), 0.01, 50, A)
    _, grad = f(A)
    h, fd = 1e-6, np.zeros_like(A)
    for i in range(3):
        for d in range(2):
            up, down = A.copy(), A.copy()
            up[i, d] += h
            down[i, d] -= h
            fd[i, d] = (f(up)[0] - f(down)[0]) / (2 * h)
    np.testing.assert_allclose(grad, fd, atol=1e-8)


def test_adam_climbs_a_concave_bowl_and_stays_in_the_box() -> None:
    peak = np.array([[2.0, 3.0]])

    def bowl(A: np.ndarray) -> tuple[float, np.ndarray]:
        return -float(np.sum((A - peak) ** 2)), -2 * (A - peak)

    lo, hi = np.array([0.0, 0.0]), np.array([10.0, 10.0])
    out = adam_ascent(bowl, np.array([[2.5, 3.4]]), lo, hi, steps=400, lr=0.01)
    np.testing.assert_allclose(out, peak, atol=0.02)
    clipped = adam_ascent(bowl, np.array([[2.5, 3.4]]), lo, np.array([10.0, 2.5]), 400, 0.01)
    assert clipped[0, 1] == 2.5 and abs(clipped[0, 0] - 2.0) < 0.02


def test_batch_is_a_pure_function_of_the_seeded_draws() -> None:
    gp = _gp(40)
    box = (np.zeros(2), np.full(2, 10.0))
    runs = [
        batch_search(gp, np.random.default_rng([0, 7]), box, box, 3, 2.0, GmesSettings())
        for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    x_star, batch = runs[0]
    assert batch.shape == (3, 2) and np.all((batch >= 0) & (batch <= 10))
    assert min(np.hypot(*(batch - x_star).T)) < 0.5  # one point climbs to x*


@pytest.mark.slow
def test_dias_with_gmes_is_dias_with_another_seeker() -> None:
    policy = make_policy("dias_gmes")  # what the commands and the benchmark build
    assert type(policy) is DiasPolicy and isinstance(policy.seeker, GmesSeeker)
    r = simulate(paper_trial("paper3", 0), policy="dias_gmes", max_iters=200)
    assert r["policy"] == "dias_gmes" and r["all_found"]
    modes = {m for traj in r["modes"] for m in traj}
    assert modes == {"warmup", "sensing", "seeking"}


@pytest.mark.slow
def test_conditioning_on_the_nearest_samples_barely_moves_the_batch() -> None:
    """The batch search keeps the 300 samples nearest x* and the starts; against all 900
    the points differ by less than a millimetre."""
    rng = np.random.default_rng(2)
    field = paper_trial("paper3", 0).field()
    X = rng.uniform(0, 10, (900, 2))
    gp = UntrainedGP().fit(X, field(X) + 0.01 * rng.standard_normal(900))
    box = (np.zeros(2), np.full(2, 10.0))
    shifts = []
    for seed in range(6):
        near, full = (
            batch_search(gp, np.random.default_rng(seed), box, box, 3, 3.0, GmesSettings(local=k))
            for k in (300, 10**6)
        )
        np.testing.assert_array_equal(near[0], full[0])  # the same x*
        shifts.append(np.abs(near[1] - full[1]).max())
    assert max(shifts) < 1e-3, shifts
