"""DoSS: the paper's centralised-information baseline (Du et al.), as its authors ran it.

Du et al. published no code; this follows the DIAS authors' re-implementation
(``docs/baselines.md``): the loop of :mod:`agent.policies.held_targets`, with targets
the top N UCB grid points (mu + beta var of the shared untrained GP), each pick
suppressing a square around it.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from agent.control.mpc import MpcSettings
from agent.estimate.acquisition import ucb
from agent.params import whole
from agent.policies.held_targets import HeldTargets
from agent.policy import RobotView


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


class DossPolicy(HeldTargets):
    """Shared-data UCB targets with suppression, min-max assigned, redrawn when all arrive."""

    meanings: ClassVar[dict[str, str]] = {
        "suppress_cells": "each pick suppresses a square of this many grid cells either side",
    }

    name = "doss"

    def __init__(
        self,
        *,
        beta0: float = 1.0,
        beta_decay: float = 0.006,
        beta_min: float = 0.3,
        suppress_cells: int = 5,
        reach_radius: float = 0.5,
        mpc: MpcSettings = MpcSettings(),
    ) -> None:
        """beta(t) = max(0.3, 1 - 0.006 t), as in the authors' DoSS script and the notes;
        each pick suppresses a square of ``suppress_cells`` grid cells either side."""
        super().__init__(
            beta0=beta0,
            beta_decay=beta_decay,
            beta_min=beta_min,
            reach_radius=reach_radius,
            mpc=mpc,
        )
        whole(self.name, 0, suppress_cells=suppress_cells)
        self.suppress_cells = suppress_cells

    def points(self, view: RobotView, t: int, n: int) -> np.ndarray:
        """Top-n suppressed UCB (mu + beta * variance) grid points."""
        score = ucb(view.mean, view.std, self.beta(t), "var")
        return view.grid.points[suppressed_top(view.grid.size, score, n, self.suppress_cells)]
