"""The loop the authors' centralised baselines share: team targets held until all arrive.

DoSS and GMES, as the DIAS authors ran them, differ only in how they draw a
batch of target points.  Every robot shares all its samples, so all hold the
same data and fit the same untrained GP (:mod:`agent.estimate.untrained_gp`); each
computes the same batch, assigns it to the robots by the permutation with the
shortest longest trip, and keeps it until every robot is within
``reach_radius`` of its own.  Since every robot decides from the same data and
positions, they agree without extra messages.  Robots fly to their targets by
the same MPC as DIAS, always in mode ``seeking`` (under the authors' found rule
a robot declares a source it passes within d).
"""

from __future__ import annotations

import itertools
from typing import ClassVar

import numpy as np

from agent.control.mpc import MpcSettings
from agent.estimate.untrained_gp import UntrainedGP
from agent.params import non_negative, positive
from agent.policy import Decision, RobotView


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


class HeldTargets:
    """Base of the shared-data baselines; a subclass supplies :meth:`points`."""

    meanings: ClassVar[dict[str, str]] = {
        "beta0": "UCB coefficient beta(t) = max(beta_min, beta0 - beta_decay * t), at t = 0",
        "beta_decay": "how fast beta(t) falls per iteration",
        "beta_min": "the floor of beta(t)",
        "reach_radius": "a batch of targets is held until every robot is this close to its own",
    }

    name = "held-targets"
    share_samples = "all"  # every sample to every peer: all robots hold the same data
    model = UntrainedGP

    def __init__(
        self,
        *,
        beta0: float,
        beta_decay: float,
        beta_min: float,
        reach_radius: float = 0.5,
        mpc: MpcSettings = MpcSettings(),
    ) -> None:
        """UCB coefficient beta(t) = max(beta_min, beta0 - beta_decay t); a batch is held
        until every robot is within ``reach_radius`` of its target."""
        non_negative(self.name, beta0=beta0, beta_decay=beta_decay, beta_min=beta_min)
        positive(self.name, reach_radius=reach_radius)
        self.beta0 = beta0
        self.beta_decay = beta_decay
        self.beta_min = beta_min
        self.reach_radius = reach_radius
        self.mpc = mpc

    def attach(self, view: RobotView) -> None:
        self.targets: dict[int, np.ndarray] = {}
        self.history: list[tuple[int, dict[int, tuple[float, float]]]] = []  # (t, targets)

    def local_coefficients(self, view: RobotView, t: int) -> None:
        return None  # no gossip: the shared data already gives every robot the same view

    def beta(self, t: int) -> float:
        return max(self.beta_min, self.beta0 - self.beta_decay * t)

    def points(self, view: RobotView, t: int, n: int) -> np.ndarray:
        """``n`` target points (n x 2, metres) for the team; the same on every robot."""
        raise NotImplementedError

    def arrived(self, view: RobotView) -> bool:
        """Whether every live robot is within ``reach_radius`` of its current target."""
        if set(self.targets) != set(view.positions):
            return True
        return all(
            np.hypot(*(view.positions[j] - self.targets[j])) < self.reach_radius
            for j in view.positions
        )

    def draw_targets(self, view: RobotView, t: int) -> dict[int, np.ndarray]:
        """A new batch, min-max assigned to the live robots."""
        ids = sorted(view.positions)
        pts = self.points(view, t, len(ids))
        robots = np.array([view.positions[j] for j in ids])
        perm = minmax_assignment(robots, pts)
        return {j: np.array(pts[perm[i]], dtype=float) for i, j in enumerate(ids)}

    def decide(self, view: RobotView, t: int, averaged: np.ndarray | None) -> Decision:
        if self.arrived(view):
            self.targets = self.draw_targets(view, t)
            self.history.append((t, {j: tuple(map(float, p)) for j, p in self.targets.items()}))
        return Decision("seeking", target=self.targets[view.id])

    def after_move(self, view: RobotView, t: int, decision: Decision) -> None:
        pass
