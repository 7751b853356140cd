"""Receding-horizon ergodic controller (in the style of Abraham and Murphey).

Each iteration the controller

1. rolls the dynamics out over the horizon with zero control (the drift), the
   nominal trajectory about which the control is a descent direction, as in
   Abraham and Murphey's implementation; rolling out the previous plan
   instead makes the bang-bang controls flip sign every step,
2. reports ``c_k``: the time average of the basis over the robot's past
   positions plus the predicted horizon (this is what the swarm averages),
3. given the swarm's averaged ``c_k`` and ``I_k``, integrates the adjoint of
   the ergodic metric backwards along the rollout and sets each planned
   control to ``-R^-1 B^T rho`` (rescaled to the bound when it exceeds it),
   with a quadratic barrier that keeps the plan inside the map, and
4. returns the first control of that plan.

It works in unit-square coordinates, with the continuous-time model of the
double integrator for the adjoint, as the decentralised ergodic controller of
Abraham and Murphey (2018) does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from agent.control.basis import CosineBasis
from agent.control.dynamics import DoubleIntegrator
from agent.params import non_negative, positive, whole


@dataclass(frozen=True)
class ErgodicSettings:
    """Receding horizon (steps), control weight, and the map-edge barrier's weight and
    margin (unit square)."""

    meanings: ClassVar[dict[str, str]] = {
        "horizon": "ergodic control: steps it plans ahead",
        "r": "ergodic control: weight of the control effort",
        "barrier_weight": "ergodic control: weight of the barrier that keeps the robot on the map",
        "barrier_margin": "ergodic control: width of that barrier, as a share of the map",
    }

    horizon: int = 15
    r: float = 0.01
    barrier_weight: float = 100.0
    barrier_margin: float = 0.01

    def __post_init__(self) -> None:
        whole("ergodic", 1, 200, horizon=self.horizon)
        positive("ergodic", r=self.r)
        non_negative("ergodic", barrier_weight=self.barrier_weight)
        if not 0 <= self.barrier_margin < 0.5:
            raise ValueError(
                f"ergodic: barrier_margin must be in [0, 0.5), got {self.barrier_margin!r}"
            )


class ErgodicController:
    """One robot's ergodic planner; holds its plan and its trajectory statistics."""

    def __init__(
        self,
        basis: CosineBasis,
        weights: np.ndarray,
        dynamics: DoubleIntegrator,
        settings: ErgodicSettings | None = None,
    ) -> None:
        self.basis = basis
        self.weights = weights
        self.dynamics = dynamics
        self.settings = settings or ErgodicSettings()
        self._past_sum = np.zeros(len(basis.k))
        self._past_count = 0
        self._rollout = np.empty((0, 4))

    def record(self, position: np.ndarray) -> None:
        """Add a visited position (unit coordinates) to the trajectory statistics."""
        self._past_sum += self.basis.values(position)[0]
        self._past_count += 1

    def predict(self, state: np.ndarray) -> np.ndarray:
        """Roll the drift out from ``state`` and return this robot's c_k."""
        self._rollout = self.dynamics.rollout(state, np.zeros((self.settings.horizon, 2)))
        horizon = self.basis.values(self._rollout[:, :2]).sum(axis=0)
        return (self._past_sum + horizon) / (self._past_count + len(self._rollout))

    def control(self, c_bar: np.ndarray, i_bar: np.ndarray) -> np.ndarray:
        """Update the plan against the swarm's (c_k, I_k) and return the first control."""
        s = self.settings
        diff = self.weights * (c_bar - i_bar)
        positions = self._rollout[:, :2]
        edx = np.einsum("hkd,k->hd", self.basis.gradients(positions), diff)
        lo, hi = s.barrier_margin, 1.0 - s.barrier_margin
        bdx = (
            2.0
            * s.barrier_weight
            * (
                np.where(positions > hi, positions - hi, 0.0)
                + np.where(positions < lo, positions - lo, 0.0)
            )
        )
        dt, gain = self.dynamics.dt, self.dynamics.velocity_gain
        rho = np.zeros(4)
        for h in range(len(positions) - 1, -1, -1):
            # rho <- rho + dt (dl/dx + A_c^T rho), A_c = [[0, gain I], [0, 0]]
            grad = np.concatenate([edx[h] + bdx[h], gain * rho[:2]])
            rho = rho + dt * grad
            with np.errstate(over="ignore"):
                u = -rho[2:] / s.r
            if not np.isfinite(u).all():  # a tiny r (1e-320): the bound, in rho's direction
                push = -rho[2:]
                u = push * (self.dynamics.u_max / max(float(np.hypot(*push)), 1e-300))
            norm = float(np.hypot(u[0], u[1]))
            if norm > self.dynamics.u_max:
                u = u * (self.dynamics.u_max / norm)
        return u
