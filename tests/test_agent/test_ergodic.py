"""Closed-loop tests for the receding-horizon ergodic controller.

The ergodic metric of the realised trajectory is computed here from the
positions (time average of the basis), not taken from the controller.
"""

from __future__ import annotations

import numpy as np
import pytest

from agent.control.basis import CosineBasis, density_coefficients
from agent.control.dynamics import DoubleIntegrator
from agent.control.ergodic import ErgodicController
from agent.estimate.grid import Grid

UNIT = Grid(bounds=((0.0, 1.0), (0.0, 1.0)), size=50)
TARGET = np.array([0.8, 0.8])


def _target_coefficients(basis: CosineBasis) -> np.ndarray:
    density = np.exp(-((UNIT.points - TARGET) ** 2).sum(axis=1) / (2 * 0.08**2))
    return density_coefficients(density, basis.values(UNIT.points))


def _metric(basis: CosineBasis, weights: np.ndarray, traj: np.ndarray, i_k: np.ndarray) -> float:
    c = basis.values(traj).mean(axis=0)
    return float((weights * (c - i_k) ** 2).sum())


def _run(kind: str, steps: int = 150):
    basis = CosineBasis(modes=10)
    weights = basis.weights(kind)
    dyn = DoubleIntegrator()
    ctrl = ErgodicController(basis, weights, dyn)
    i_k = _target_coefficients(basis)
    state = np.array([0.1, 0.1, 0.0, 0.0])  # the corner opposite the target
    ctrl.record(state[:2])
    traj, controls = [state[:2].copy()], []
    for _ in range(steps):
        c = ctrl.predict(state)
        u = ctrl.control(c, i_k)
        controls.append(u)
        state = dyn.step(state, u)
        ctrl.record(state[:2])
        traj.append(state[:2].copy())
    return basis, weights, i_k, np.array(traj), np.array(controls)


@pytest.mark.parametrize("kind", ["paper", "authors"])
def test_single_robot_covers_target_corner(kind: str) -> None:
    basis, weights, i_k, traj, controls = _run(kind)
    start = _metric(basis, weights, traj[:1], i_k)
    end = _metric(basis, weights, traj, i_k)
    assert end < 0.05 * start, (start, end)
    # it reaches the target region and spends most of the time there
    dist = np.hypot(*(traj - TARGET).T)
    assert dist.min() < 0.05
    assert (dist < 0.2).mean() > 0.5
    # the input bound holds (radial rescaling, round-off only)
    assert np.hypot(*controls.T).max() <= 1.0 + 1e-12
    # the soft barrier keeps it inside the map
    assert traj.min() > -0.05
    assert traj.max() < 1.05


def test_predicted_coefficients_closed_form() -> None:
    """c_k = (sum of f_k over the past + over the zero-control rollout) / count."""
    basis = CosineBasis(modes=6)
    dyn = DoubleIntegrator()
    ctrl = ErgodicController(basis, basis.weights(), dyn)
    past = np.array([[0.2, 0.3], [0.25, 0.32], [0.3, 0.35]])
    for p in past:
        ctrl.record(p)
    state = np.array([0.3, 0.35, 0.4, -0.2])
    c = ctrl.predict(state)
    h = ctrl.settings.horizon
    # drift: velocity constant, position advances by dt * gain * v per step
    steps = np.arange(1, h + 1)[:, None]
    drift = state[:2] + steps * dyn.dt * dyn.velocity_gain * state[2:]
    pts = np.vstack([past, drift])
    k1, k2 = basis.k.T
    f = np.cos(np.pi * k1 * pts[:, :1]) * np.cos(np.pi * k2 * pts[:, 1:]) / basis.h
    np.testing.assert_allclose(c, f.mean(axis=0), rtol=1e-12, atol=1e-14)
