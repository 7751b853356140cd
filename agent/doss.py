"""DoSS: the paper's centralised-information baseline (Du et al.), as its authors ran it.

Du et al. published no code; this follows the authors' re-implementation
(``docs/baselines.md``).  Every robot shares all its samples with every peer, so
all robots hold the same data, fit the same untrained GP (gpytorch's initial
hyperparameters, on standardised targets) and compute the same targets: the top
N UCB grid points with suppression, assigned to robots by the permutation with
the shortest longest trip.  New targets are drawn only once every robot is
within ``reach_radius`` of its own; since every robot decides from the same data
and positions, they agree without extra messages.  Robots fly to their targets
by the same MPC as DIAS, always in mode ``seeking`` (under the authors' found
rule a robot declares a source it passes within d).
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np
from sklearn.gaussian_process.kernels import ConstantKernel, Kernel, Matern, WhiteKernel

from agent.gp import GaussianProcess, GPSettings
from agent.mpc import SeekingMPC
from agent.policy import Decision

if TYPE_CHECKING:
    from agent.brain import Brain

SOFTPLUS_0 = 0.6931  # gpytorch's initial length scale and output scale, softplus(0)
GPYTORCH_NOISE = 0.6932  # its initial likelihood noise (softplus(0) plus the 1e-4 floor)


def untrained_kernel() -> Kernel:
    """gpytorch's scaled Matérn 5/2 at its initial values, fixed: the authors never trained it."""
    return ConstantKernel(SOFTPLUS_0, "fixed") * Matern(SOFTPLUS_0, "fixed", nu=2.5) + WhiteKernel(
        GPYTORCH_NOISE, "fixed"
    )


class StandardisedGP(GaussianProcess):
    """The fixed GP fitted to standardised targets (as sklearn's StandardScaler: std ~0 -> 1).

    ``predict`` answers in the original units (for observers); the model's own,
    standardised scale is what UCB uses, via :meth:`standardise`.
    """

    def __init__(self, settings: GPSettings | None = None) -> None:
        super().__init__(settings, kernel=untrained_kernel())
        self.y_mean, self.y_std = 0.0, 1.0

    def fit(self, X: np.ndarray, y: np.ndarray) -> StandardisedGP:
        y = np.asarray(y, dtype=float).ravel()
        self.y_mean = float(y.mean()) if y.size else 0.0
        sd = float(y.std()) if y.size else 0.0
        self.y_std = sd if sd > 10 * np.finfo(float).eps else 1.0  # StandardScaler's zero test
        super().fit(X, (y - self.y_mean) / self.y_std)
        return self

    def predict(self, P: np.ndarray, return_std: bool = False):
        out = super().predict(P, return_std=return_std)
        if not return_std:
            return out * self.y_std + self.y_mean
        mean, sd = out
        return mean * self.y_std + self.y_mean, sd * self.y_std

    def standardise(self, mean: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance in the model's standardised units, from ``predict``'s output."""
        return (mean - self.y_mean) / self.y_std, np.square(std / self.y_std)


def suppressed_top(grid_size: int, score: np.ndarray, n: int, radius: int = 5) -> list[int]:
    """Indices of the ``n`` best grid points, each pick excluding a (2r+1)^2 square around it.

    Ties go to the lowest index (``argmax``); the grid is row-major (iy * size + ix).
    """
    s = np.asarray(score, dtype=float).reshape(grid_size, grid_size).copy()
    picks: list[int] = []
    for _ in range(n):
        if not np.isfinite(s).any():
            break
        k = int(np.argmax(s))
        picks.append(k)
        iy, ix = divmod(k, grid_size)
        s[max(0, iy - radius) : iy + radius + 1, max(0, ix - radius) : ix + radius + 1] = -np.inf
    return picks


def minmax_assignment(robots: np.ndarray, targets: np.ndarray) -> tuple[int, ...]:
    """The permutation ``p`` (robot i -> target p[i]) minimising the longest robot-target
    distance, by brute force; ties go to the first permutation in lexicographic order."""
    d = np.hypot(*(robots[:, None, :] - targets[None, :, :]).transpose(2, 0, 1))
    n = len(robots)
    best, best_cost = tuple(range(n)), np.inf
    for p in itertools.permutations(range(len(targets)), n):
        cost = max(d[i, p[i]] for i in range(n))
        if cost < best_cost:
            best, best_cost = p, cost
    return best


class DossPolicy:
    """Shared-data UCB targets with suppression, min-max assigned, redrawn when all arrive."""

    name = "doss"
    share_samples = "all"  # the brain sends every sample to every peer

    def __init__(
        self,
        beta0: float = 3.0,
        beta_decay: float = 0.0019,
        beta_min: float = 0.3,
        suppress_cells: int = 5,
        reach_radius: float = 0.5,
    ) -> None:
        """beta(t) = max(beta_min, beta0 - beta_decay t): 3 - 0.0019 t as in the authors' DoSS
        script (the implementation notes' max(0.3, 1 - 0.006 t) is ``beta0=1,
        beta_decay=0.006``; with it DoSS took 679 to over 1000 iterations on paper3 trials
        0-4, against the authors' 110)."""
        self.beta0 = beta0
        self.beta_decay = beta_decay
        self.beta_min = beta_min
        self.suppress_cells = suppress_cells
        self.reach_radius = reach_radius

    def attach(self, brain: Brain) -> None:
        s = brain.settings
        brain.gp = StandardisedGP(s.gp)
        self.mpc = SeekingMPC(brain.dynamics, horizon=s.mpc_horizon, r=s.mpc_r)
        self.targets: dict[int, np.ndarray] = {}
        self.history: list[tuple[int, dict[int, tuple[float, float]]]] = []  # (t, targets)

    def local_coefficients(self, brain: Brain, t: int) -> None:
        return None  # no gossip: the shared data already gives every robot the same view

    def beta(self, t: int) -> float:
        return max(self.beta_min, self.beta0 - self.beta_decay * t)

    def arrived(self, brain: Brain) -> bool:
        """Whether every live robot is within ``reach_radius`` of its current target."""
        if set(self.targets) != set(brain.positions):
            return True
        return all(
            np.hypot(*(brain.positions[j] - self.targets[j])) < self.reach_radius
            for j in brain.positions
        )

    def draw_targets(self, brain: Brain, t: int) -> dict[int, np.ndarray]:
        """Top-N suppressed UCB (mu + beta * variance, standardised) points, min-max assigned."""
        gp = brain.gp
        assert isinstance(gp, StandardisedGP)
        mu, var = gp.standardise(brain.mean, brain.std)
        ids = sorted(brain.positions)
        picks = suppressed_top(brain.grid.size, mu + self.beta(t) * var, len(ids))
        pts = brain.grid.points[picks]
        robots = np.array([brain.positions[j] for j in ids])
        perm = minmax_assignment(robots, pts)
        return {j: pts[perm[i]].copy() for i, j in enumerate(ids)}

    def decide(self, brain: Brain, t: int, averaged: np.ndarray | None) -> Decision:
        if self.arrived(brain):
            self.targets = self.draw_targets(brain, t)
            self.history.append((t, {j: tuple(map(float, p)) for j, p in self.targets.items()}))
        target = self.targets[brain.id]
        u = self.mpc(brain.state, brain.grid.to_unit(target))
        return Decision("seeking", u, target)

    def after_move(self, brain: Brain, t: int, decision: Decision) -> None:
        pass
