"""GreedyBO: the paper's greedy Bayesian-optimisation baseline, as its authors ran it.

Each robot flies by MPC to the grid point of its own Voronoi cell with the
highest UCB = mu + beta * sigma (sigma the GP standard deviation), with no
exploration phase and no gossip.  Left alone, UCB keeps pointing at a peak the
robot already sits on (high mean, low spread), so the robot remembers the
targets it has reached and skips candidates near them and near declared
sources.  Its mode is always ``seeking``: the authors' GreedyBO had no warm-up,
and under their found rule a robot declares a source only while seeking.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from agent.control.mpc import SeekingMPC
from agent.policy import Decision

if TYPE_CHECKING:
    from agent.brain import Brain


class GreedyBOPolicy:
    """Seek the highest UCB point of the own cell, skipping visited targets and found sources."""

    name = "greedybo"

    def __init__(
        self,
        ucb_beta: float = 3.0,
        mpc_horizon: int = 20,
        mpc_r: float = 0.001,
        visited_radius: float = 0.4,
        skip_radius: float = 1.0,
    ) -> None:
        """``visited_radius``: a target counts as visited once the robot came this close
        (the paper's found radius d, so reaching a true peak also declares it);
        ``skip_radius``: candidates this close to a visited target or a declared source
        are skipped (the 1 m the authors ignore around found sources)."""
        self.ucb_beta = ucb_beta
        self.mpc_horizon = mpc_horizon
        self.mpc_r = mpc_r
        self.visited_radius = visited_radius
        self.skip_radius = skip_radius

    def attach(self, brain: Brain) -> None:
        self.mpc = SeekingMPC(brain.dynamics, horizon=self.mpc_horizon, r=self.mpc_r)
        self.visited: list[np.ndarray] = []

    def local_coefficients(self, brain: Brain, t: int) -> None:
        return None  # no gossip: each robot decides from its own GP and cell alone

    def target(self, brain: Brain) -> np.ndarray | None:
        """Highest-UCB admissible grid point of the cell; if every point of the cell is
        excluded, the most uncertain one (there is nothing greedy left to exploit)."""
        idx = np.flatnonzero(brain.cell)
        if idx.size == 0:
            return None
        pts = brain.grid.points[idx]
        ucb = brain.mean[idx] + self.ucb_beta * brain.std[idx]
        avoid = self.visited + [np.asarray(q, dtype=float) for q in brain.known.values()]
        ok = np.ones(idx.size, dtype=bool)
        for q in avoid:
            ok &= np.hypot(*(pts - q).T) >= self.skip_radius
        if not ok.any():
            return pts[int(np.argmax(brain.std[idx]))]
        return pts[ok][int(np.argmax(ucb[ok]))]

    def decide(self, brain: Brain, t: int, averaged: np.ndarray | None) -> Decision:
        target = self.target(brain)
        goal = brain.position if target is None else target
        u = self.mpc(brain.state, brain.grid.to_unit(goal))
        return Decision("seeking", u, target)

    def after_move(self, brain: Brain, t: int, decision: Decision) -> None:
        if decision.target is None:
            return
        if np.hypot(*(brain.position - decision.target)) < self.visited_radius:
            self.visited.append(np.asarray(decision.target, dtype=float).copy())
