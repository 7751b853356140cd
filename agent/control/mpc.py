"""Source-seeking model predictive control on the double integrator.

The MPC drives the robot's position to a target (the current source estimate)
over a short horizon. It is a condensed QP solved by OSQP: the decision
variables are the ``H`` controls only, the predicted states being affine in
them, so the Hessian and constraint matrix are constant and the solver is set
up once; each call only updates the linear cost term.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import osqp
from scipy import sparse

from agent.control.dynamics import DoubleIntegrator
from agent.params import positive, whole

# Fallback proportional-derivative gains. With p'' = velocity_gain * u (0.8), kp = kd = 5
# gives natural frequency 2 rad/s and critical damping, before saturation.
_FALLBACK_KP = 5.0
_FALLBACK_KD = 5.0


@dataclass(frozen=True)
class MpcSettings:
    """What a policy asks of the brain's seeking controller: horizon and control weight."""

    meanings: ClassVar[dict[str, str]] = {
        "horizon": "seeking MPC: steps it plans ahead",
        "r": "seeking MPC: weight of the control effort against the distance to the target",
    }

    horizon: int = 10
    r: float = 0.01

    def __post_init__(self) -> None:
        whole("mpc", 1, 100, horizon=self.horizon)
        positive("mpc", r=self.r)


class SeekingMPC:
    """Receding-horizon controller steering the position toward a target.

    Cost over the horizon ``H``::

        sum_{k=1..H} q ||p_k - target||^2 + q_velocity ||v_k||^2
        + sum_{k=0..H-1} r ||u_k||^2

    The disk bound ``||u_k||_2 <= u_max`` is a second-order cone, which OSQP (a
    QP solver) cannot take directly. It is replaced by the INSCRIBED regular
    polygon with ``polygon_sides`` facets, ``n_j . u <= u_max cos(pi / sides)``,
    so every feasible ``u`` also satisfies the true bound. The polygon is
    conservative by at most ``1 - cos(pi / sides)`` of ``u_max`` (1.9 % at 16
    sides, worst at facet midpoints; vertices lie on the circle).

    If the unconstrained minimiser (a precomputed affine map of state and
    target) already lies in the polygon it is returned without calling OSQP:
    it is then the exact QP optimum, it is ~20x faster, and it skips OSQP's
    unconditional "Polishing not needed" console message.

    Outputs are deterministic: warm starting is off and the rho that adaptive
    rho may have changed is restored after every solve, so a reused object gives
    the same bits as a fresh one for the same inputs.
    """

    def __init__(
        self,
        dynamics: DoubleIntegrator,
        horizon: int = 10,
        q: float = 1.0,
        r: float = 0.01,
        polygon_sides: int = 16,
        q_velocity: float = 0.0,
    ) -> None:
        if horizon < 1:
            raise ValueError("horizon must be >= 1")
        if polygon_sides < 3:
            raise ValueError("polygon_sides must be >= 3")
        if r <= 0.0 or q < 0.0 or q_velocity < 0.0:
            raise ValueError("need r > 0 and q, q_velocity >= 0 for a strictly convex QP")
        self.dynamics = dynamics
        self.horizon = horizon
        self.q = q
        self.r = r
        self.q_velocity = q_velocity
        self.polygon_sides = polygon_sides
        self.fallbacks = 0

        n_u = 2 * horizon
        a, b = dynamics.A, dynamics.B
        # Stacked prediction X = Phi s0 + Gamma U, X = (s_1, ..., s_H), U = (u_0, ..., u_{H-1}).
        phi = np.zeros((4 * horizon, 4))
        gamma = np.zeros((4 * horizon, n_u))
        a_pow = [np.eye(4)]
        for _ in range(horizon):
            a_pow.append(a @ a_pow[-1])
        for k in range(1, horizon + 1):
            rows = slice(4 * (k - 1), 4 * k)
            phi[rows] = a_pow[k]
            for j in range(k):
                gamma[rows, 2 * j : 2 * j + 2] = a_pow[k - 1 - j] @ b

        w = np.tile(np.array([q, q, q_velocity, q_velocity]), horizon)
        gw = gamma.T * w  # Gamma^T W
        # The cost equals 2 * (1/2 U'PU + c'U) + const with P = Gamma^T W Gamma + rI and
        # c = Gamma^T W (Phi s0 - X_ref), X_ref = (target, 0, 0) per step, i.e. c = F s0 - G t.
        hessian = gw @ gamma + r * np.eye(n_u)
        hessian = 0.5 * (hessian + hessian.T)
        selector = np.tile(np.vstack((np.eye(2), np.zeros((2, 2)))), (horizon, 1))
        lin_state = gw @ phi
        lin_target = gw @ selector
        # With r = 0.01 the Hessian is ~0.01 I, so OSQP's absolute tolerances on the unscaled
        # residuals would allow control errors ~100x eps; rescale the cost so its Hessian has
        # unit mean eigenvalue (same minimiser, tolerances now meaningful in control units).
        scale = n_u / float(np.trace(hessian))
        self._hessian = scale * hessian
        self._lin_state = scale * lin_state
        self._lin_target = scale * lin_target
        # Unconstrained minimiser U* = -P^{-1} c, affine in (s0, target); used as an exact fast
        # path when it already satisfies the polygon (then it IS the QP optimum).
        self._free_state = -np.linalg.solve(self._hessian, self._lin_state)
        self._free_target = np.linalg.solve(self._hessian, self._lin_target)

        angles = 2.0 * np.pi * np.arange(polygon_sides) / polygon_sides
        self._normals = np.column_stack((np.cos(angles), np.sin(angles)))
        self._facet_bound = dynamics.u_max * np.cos(np.pi / polygon_sides)
        a_con = sparse.kron(sparse.eye(horizon), sparse.csc_matrix(self._normals), format="csc")
        upper = np.full(a_con.shape[0], self._facet_bound)
        lower = np.full(a_con.shape[0], -np.inf)

        # Settings tuned on random seeking problems (median ~260 ADMM iterations at rho = 1).
        self._rho = 1.0
        self._solver = osqp.OSQP()
        self._solver.setup(
            sparse.triu(sparse.csc_matrix(self._hessian), format="csc"),
            np.zeros(n_u),
            a_con,
            lower,
            upper,
            rho=self._rho,
            alpha=1.6,
            eps_abs=1e-6,
            eps_rel=1e-6,
            max_iter=20000,
            check_termination=10,
            polishing=True,
            warm_starting=False,
            adaptive_rho=1,  # OSQP_ADAPTIVE_RHO_UPDATE_ITERATIONS: iteration-, not time-based
            adaptive_rho_interval=50,
            verbose=False,
        )

    def plan(self, state: np.ndarray, target: np.ndarray) -> np.ndarray:
        """All ``H`` planned controls, shape ``(H, 2)``, each within the disk.

        Falls back to a saturated PD toward the target (held over the horizon,
        counted in ``self.fallbacks``) if OSQP does not report solved.
        """
        s = np.asarray(state, dtype=float).reshape(4)
        t = np.asarray(target, dtype=float).reshape(2)
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(t))):
            raise ValueError("state and target must be finite")
        free = (self._free_state @ s + self._free_target @ t).reshape(self.horizon, 2)
        if np.all(free @ self._normals.T <= self._facet_bound):
            # Strictly convex QP whose unconstrained minimiser is feasible: that is the optimum.
            controls = free
        else:
            controls = self._solve_qp(s, t)
            if controls is None:
                self.fallbacks += 1
                return np.tile(self._fallback(s, t), (self.horizon, 1))
        # Safety net against solver tolerance: never return an input outside the disk.
        return np.array([self.dynamics.clip_control(u) for u in controls])

    def _solve_qp(self, state: np.ndarray, target: np.ndarray) -> np.ndarray | None:
        """OSQP solution ``(H, 2)`` of the polygon-constrained QP, or None if not solved."""
        self._solver.update(q=self._lin_state @ state - self._lin_target @ target)
        result = self._solver.solve(raise_error=False)
        if result.info.rho_updates:
            # Adaptive rho persists inside the solver; restore it so the next call starts
            # exactly as a fresh object would (warm starting is off, so nothing else carries).
            self._solver.update_settings(rho=self._rho)
        if result.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            return None
        return np.asarray(result.x, dtype=float).reshape(self.horizon, 2)

    def __call__(self, state: np.ndarray, target: np.ndarray) -> np.ndarray:
        """First control ``u_0`` of the plan, shape ``(2,)``, with ``||u|| <= u_max``."""
        return self.plan(state, target)[0]

    def _fallback(self, state: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Saturated PD toward the target: crude but always defined."""
        u = _FALLBACK_KP * (target - state[:2]) - _FALLBACK_KD * state[2:]
        return self.dynamics.clip_control(u)
