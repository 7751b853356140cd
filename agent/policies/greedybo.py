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

from typing import ClassVar

import numpy as np

from agent.control.mpc import MpcSettings
from agent.estimate.acquisition import ucb
from agent.estimate.gp import GaussianProcess
from agent.params import non_negative, positive
from agent.policy import Decision, RobotView


class GreedyBOPolicy:
    """Seek the highest UCB point of the own cell, skipping visited targets and found sources."""

    meanings: ClassVar[dict[str, str]] = {
        "ucb_beta": "the target is the cell's best mu + ucb_beta * std",
        "visited_radius": "a target counts as visited once the robot came this close (m)",
        "skip_radius": "candidates this close to a visited target or a found source are skipped",
    }

    name = "greedybo"
    share_samples = "cell"
    model = GaussianProcess

    def __init__(
        self,
        *,
        ucb_beta: float = 3.0,
        visited_radius: float = 0.4,
        skip_radius: float = 1.0,
        mpc: MpcSettings = MpcSettings(horizon=20, r=0.001),
    ) -> None:
        """``visited_radius``: a target counts as visited once the robot came this close
        (the paper's found radius d, so reaching a true peak also declares it);
        ``skip_radius``: candidates this close to a visited target or a declared source
        are skipped (the 1 m the authors ignore around found sources); ``mpc``: the
        authors' GreedyBO flew with a 20-step horizon and r = 0.001."""
        non_negative(self.name, ucb_beta=ucb_beta, skip_radius=skip_radius)
        positive(self.name, visited_radius=visited_radius)
        self.ucb_beta = ucb_beta
        self.visited_radius = visited_radius
        self.skip_radius = skip_radius
        self.mpc = mpc

    def attach(self, view: RobotView) -> None:
        self.visited: list[np.ndarray] = []

    def local_coefficients(self, view: RobotView, t: int) -> None:
        return None  # no gossip: each robot decides from its own GP and cell alone

    def target(self, view: RobotView) -> np.ndarray | None:
        """Highest-UCB admissible grid point of the cell; if every point of the cell is
        excluded, the most uncertain one (there is nothing greedy left to exploit)."""
        idx = np.flatnonzero(view.cell)
        if idx.size == 0:
            return None
        pts = view.grid.points[idx]
        score = ucb(view.mean[idx], view.std[idx], self.ucb_beta)
        avoid = self.visited + [np.asarray(q, dtype=float) for q in view.known.values()]
        ok = np.ones(idx.size, dtype=bool)
        for q in avoid:
            ok &= np.hypot(*(pts - q).T) >= self.skip_radius
        if not ok.any():
            return pts[int(np.argmax(view.std[idx]))]
        return pts[ok][int(np.argmax(score[ok]))]

    def decide(self, view: RobotView, t: int, averaged: np.ndarray | None) -> Decision:
        return Decision("seeking", target=self.target(view))

    def after_move(self, view: RobotView, t: int, decision: Decision) -> None:
        if decision.target is None:
            return
        if np.hypot(*(view.position - decision.target)) < self.visited_radius:
            self.visited.append(np.asarray(decision.target, dtype=float).copy())
