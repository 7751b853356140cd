"""A whole policy in one file, outside the package tree: a lawnmower sweep.

Robot i of n sweeps the i-th vertical strip of the map in rows ``spacing``
apart, seeking each waypoint by the brain's MPC until it is within ``reach``
of it.  It needs no estimate and no gossip; it shows what a new policy costs.
"""

from __future__ import annotations

import numpy as np

from agent.control.mpc import MpcSettings
from agent.estimate.gp import GaussianProcess
from agent.policy import Decision, RobotView


class SweepPolicy:
    name = "sweep"
    share_samples = "cell"
    model = GaussianProcess
    mpc = MpcSettings()

    def __init__(self, n_robots: int = 3, spacing: float = 0.8, reach: float = 0.3) -> None:
        self.n_robots = n_robots
        self.spacing = spacing
        self.reach = reach

    def attach(self, view: RobotView) -> None:
        (x0, x1), (y0, y1) = view.grid.bounds
        width = (x1 - x0) / self.n_robots
        left, right = x0 + view.id * width + 0.2, x0 + (view.id + 1) * width - 0.2
        rows = np.arange(y0 + self.spacing / 2, y1, self.spacing)
        self.waypoints = [
            np.array([x, y])
            for k, y in enumerate(rows)
            for x in ((left, right) if k % 2 == 0 else (right, left))
        ]

    def local_coefficients(self, view: RobotView, t: int) -> None:
        return None

    def decide(self, view: RobotView, t: int, averaged: np.ndarray | None) -> Decision:
        while self.waypoints and np.hypot(*(view.position - self.waypoints[0])) < self.reach:
            self.waypoints.pop(0)
        return Decision("seeking", target=self.waypoints[0] if self.waypoints else None)

    def after_move(self, view: RobotView, t: int, decision: Decision) -> None:
        pass
