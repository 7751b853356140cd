"""Tests for the double-integrator model and the source-seeking MPC."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from agent.control.dynamics import DoubleIntegrator
from agent.control.mpc import SeekingMPC

DYN = DoubleIntegrator()


def _random_problems(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [
        (np.r_[rng.uniform(0, 1, 2), rng.normal(0, 0.3, 2)], rng.uniform(0, 1, 2)) for _ in range(n)
    ]


def _condensed_quadratic(
    dyn: DoubleIntegrator, horizon: int, q: float, r: float, qv: float, state, target
) -> tuple[np.ndarray, np.ndarray]:
    """Cost as 1/2 U'HU + g'U, built independently by differentiating a rollout.

    The dynamics are linear, so the rollout is affine in U and each column of the
    prediction matrix is the response to a unit control.
    """
    n_u = 2 * horizon
    zero = np.zeros((horizon, 2))
    dt, g = dyn.dt, dyn.velocity_gain

    def roll(controls: np.ndarray, s0: np.ndarray) -> np.ndarray:
        p, v, out = s0[:2].copy(), s0[2:].copy(), []
        for u in controls:
            p, v = p + dt * g * v, v + dt * u
            out.append(np.r_[p, v])
        return np.array(out).reshape(-1)

    free = roll(zero, np.asarray(state, float))
    gamma = np.empty((4 * horizon, n_u))
    for i in range(n_u):
        e = np.zeros(n_u)
        e[i] = 1.0
        gamma[:, i] = roll(e.reshape(horizon, 2), np.zeros(4))
    ref = np.tile(np.r_[target, 0.0, 0.0], horizon)
    w = np.tile([q, q, qv, qv], horizon)
    hess = 2.0 * (gamma.T @ (w[:, None] * gamma) + r * np.eye(n_u))
    grad = 2.0 * gamma.T @ (w * (free - ref))
    return hess, grad


# --- dynamics -------------------------------------------------------------------------------


def test_step_matches_closed_form() -> None:
    s = np.array([0.2, 0.3, 0.5, -0.4])
    u = np.array([0.6, 0.3])  # inside the bound, so unclipped
    out = DYN.step(s, u)
    expected = np.array(
        [0.2 + 0.1 * 0.8 * 0.5, 0.3 + 0.1 * 0.8 * -0.4, 0.5 + 0.1 * 0.6, -0.4 + 0.1 * 0.3]
    )
    assert np.array_equal(out, expected)


def test_step_clips_before_integrating() -> None:
    s = np.zeros(4)
    out = DYN.step(s, np.array([3.0, 4.0]))
    assert np.allclose(out, [0.0, 0.0, 0.06, 0.08])


def test_matrices_reproduce_step() -> None:
    rng = np.random.default_rng(3)
    a, b = DYN.A, DYN.B
    assert a.shape == (4, 4) and b.shape == (4, 2)
    for _ in range(50):
        s = rng.normal(size=4)
        u = DYN.clip_control(rng.normal(size=2))
        assert np.allclose(a @ s + b @ u, DYN.step(s, u), rtol=0, atol=1e-15)


def test_rollout_matches_repeated_step() -> None:
    rng = np.random.default_rng(4)
    s0 = np.array([0.1, 0.9, 0.0, 0.2])
    controls = rng.normal(size=(7, 2))
    states = DYN.rollout(s0, controls)
    assert states.shape == (7, 4)
    s = s0
    for k, u in enumerate(controls):
        s = DYN.step(s, u)
        assert np.array_equal(states[k], s)


def test_clip_control() -> None:
    inside = np.array([0.3, -0.4])
    assert np.array_equal(DYN.clip_control(inside), inside)
    out = DYN.clip_control(np.array([3.0, -4.0]))
    assert np.isclose(np.linalg.norm(out), 1.0)
    assert np.allclose(out, [0.6, -0.8])
    # 2-norm, not per-component: (0.9, 0.9) has norm > 1 and must be rescaled.
    assert np.linalg.norm(DYN.clip_control(np.array([0.9, 0.9]))) <= 1.0 + 1e-12
    assert np.allclose(DoubleIntegrator(u_max=2.0).clip_control([0.0, 5.0]), [0.0, 2.0])


# --- MPC ------------------------------------------------------------------------------------


def test_respects_input_bound() -> None:
    mpc = SeekingMPC(DYN)
    for s, t in _random_problems(200, seed=0):
        controls = mpc.plan(s, t)
        assert controls.shape == (mpc.horizon, 2)
        assert np.all(np.linalg.norm(controls, axis=1) <= 1.0 + 1e-9)
        u0 = mpc(s, t)
        assert u0.shape == (2,)
        assert np.array_equal(u0, controls[0])
    assert mpc.fallbacks == 0


def test_reaches_target_closed_loop() -> None:
    mpc = SeekingMPC(DYN)
    start, target = np.array([0.1, 0.1]), np.array([0.7, 0.6])
    s = np.r_[start, 0.0, 0.0]
    path = []
    for _ in range(200):
        s = DYN.step(s, mpc(s, target))
        path.append(s[:2])
    path = np.array(path)
    assert np.linalg.norm(s[:2] - target) < 0.01
    assert np.linalg.norm(s[2:]) < 0.01
    # Overshoot past the target along the approach direction (measured ~0.05 for a 0.78 trip)
    # and deviation from the straight line (~0.02, the polygon vertices bend the path).
    heading = (target - start) / np.linalg.norm(target - start)
    lateral = np.array([-heading[1], heading[0]])
    assert np.max((path - target) @ heading) < 0.1
    assert np.max(np.abs((path - target) @ lateral)) < 0.05
    assert np.max(np.linalg.norm(path - target, axis=1)) <= np.linalg.norm(target - start) + 1e-9
    assert mpc.fallbacks == 0


@pytest.mark.parametrize("qv", [0.0, 0.5])
def test_unconstrained_matches_normal_equations(qv: float) -> None:
    dyn = DoubleIntegrator(u_max=1e6)
    mpc = SeekingMPC(dyn, horizon=8, q=2.0, r=0.05, q_velocity=qv)
    for s, t in _random_problems(20, seed=1):
        hess, grad = _condensed_quadratic(dyn, 8, 2.0, 0.05, qv, s, t)
        expected = np.linalg.solve(hess, -grad).reshape(8, 2)
        assert np.allclose(mpc.plan(s, t), expected, rtol=0, atol=1e-4)
        # The OSQP path itself (bypassing the exact unconstrained shortcut).
        assert np.allclose(mpc._solve_qp(s, t), expected, rtol=0, atol=1e-4)


def test_constrained_matches_slsqp_reference() -> None:
    horizon, sides = 6, 16
    mpc = SeekingMPC(DYN, horizon=horizon, polygon_sides=sides)
    angles = 2 * np.pi * np.arange(sides) / sides
    normals = np.column_stack((np.cos(angles), np.sin(angles)))
    bound = np.cos(np.pi / sides)
    for s, t in _random_problems(8, seed=2):
        hess, grad = _condensed_quadratic(DYN, horizon, 1.0, 0.01, 0.0, s, t)
        cons = {
            "type": "ineq",
            "fun": lambda x: bound - (x.reshape(-1, 2) @ normals.T).ravel(),
            "jac": lambda x: -np.kron(np.eye(horizon), normals),
        }
        ref = minimize(
            lambda x, h=hess, g=grad: 0.5 * x @ h @ x + g @ x,
            np.zeros(2 * horizon),
            jac=lambda x, h=hess, g=grad: h @ x + g,
            constraints=[cons],
            method="SLSQP",
            options={"ftol": 1e-14, "maxiter": 500},
        )
        assert ref.success
        assert np.allclose(mpc.plan(s, t).ravel(), ref.x, rtol=0, atol=1e-4)


def test_deterministic_fresh_vs_reused() -> None:
    problems = _random_problems(40, seed=6)
    reused = SeekingMPC(DYN)
    seq_reused = [reused.plan(s, t) for s, t in problems]
    seq_fresh = [SeekingMPC(DYN).plan(s, t) for s, t in problems]
    fresh_seq_obj = SeekingMPC(DYN)
    seq_second = [fresh_seq_obj.plan(s, t) for s, t in problems]
    for a, b, c in zip(seq_reused, seq_fresh, seq_second, strict=True):
        assert a.tobytes() == b.tobytes() == c.tobytes()


def test_fallback_counts_and_respects_bound() -> None:
    mpc = SeekingMPC(DYN)
    mpc._solve_qp = lambda state, target: None  # simulate a solver failure
    s, t = np.array([0.1, 0.1, 0.0, 0.0]), np.array([0.9, 0.9])
    u = mpc(s, t)
    assert mpc.fallbacks == 1
    assert np.linalg.norm(u) <= 1.0 + 1e-12
    assert u @ (t - s[:2]) > 0  # heads toward the target


def test_rejects_non_finite() -> None:
    with pytest.raises(ValueError):
        SeekingMPC(DYN)(np.array([np.nan, 0, 0, 0]), np.zeros(2))
