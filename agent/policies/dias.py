"""The DIAS policy: the paper's hybrid controller.

Each iteration the robot looks for potential sources in its own Voronoi cell
(strict local maxima of the GP mean whose lower confidence bound exceeds the
decaying threshold tau(t)).  If there is one it seeks the most confident with
MPC (exploitation); otherwise it runs multi-robot ergodic control on the
expected information density (exploration).  The source-seeking target is a
plug-in (:class:`LcbPeaks` by default), which is how DIAS_with_GMES differs
from DIAS and nothing else.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from agent.control.basis import CosineBasis
from agent.control.ergodic import ErgodicController, ErgodicSettings
from agent.control.mpc import SeekingMPC
from agent.estimate.peaks import candidate_peaks
from agent.policy import Decision, TargetProvider

if TYPE_CHECKING:
    from agent.brain import Brain
    from agent.estimate.grid import Grid


def spread(std: np.ndarray | float, kind: str) -> np.ndarray | float:
    """The paper's sigma^2 (``var``) or the authors' sigma (``std``)."""
    return std if kind == "std" else np.square(std)


@lru_cache(maxsize=8)
def _grid_basis(grid: Grid, basis: CosineBasis) -> np.ndarray:
    """Basis values at the grid points in unit coordinates, shared by all robots."""
    values = basis.values(grid.to_unit(grid.points))
    values.setflags(write=False)
    return values


class LcbPeaks:
    """The paper's target: the candidate peak in the cell with the highest LCB above tau(t)."""

    name = "lcb"

    def __init__(self) -> None:
        self.stuck: list[np.ndarray] = []

    def propose(self, brain: Brain, t: int) -> np.ndarray | None:
        s = brain.settings
        peaks = candidate_peaks(brain.grid, brain.mean, brain.cell)
        peaks = [p for p in peaks if self._admissible(brain, p)]
        if not peaks:
            return None
        pts = np.array(peaks)
        mu, sd = brain.gp.predict(pts, return_std=True)
        lcb = mu - s.beta * spread(sd, s.lcb_spread)
        best = int(np.argmax(lcb))
        return pts[best] if lcb[best] > s.tau(t) else None

    def _admissible(self, brain: Brain, p: np.ndarray) -> bool:
        s = brain.settings
        near_found = any(
            np.hypot(*(p - np.asarray(q))) < s.found_ignore_radius for q in brain.known.values()
        )
        near_stuck = any(np.hypot(*(p - q)) < s.stuck_radius for q in self.stuck)
        return not (near_found or near_stuck)

    def mark_stuck(self, point: np.ndarray) -> None:
        self.stuck.append(np.asarray(point, dtype=float).copy())


class DiasPolicy:
    """Hybrid controller: LCB source identification, MPC seeking, ergodic active sensing."""

    name = "dias"

    def __init__(self, seeker: TargetProvider | None = None) -> None:
        self.seeker = seeker if seeker is not None else LcbPeaks()

    def attach(self, brain: Brain) -> None:
        s = brain.settings
        self.basis = CosineBasis(s.modes, (1.0, 1.0))
        self.grid_basis = _grid_basis(brain.grid, self.basis)
        self.uniform = self.grid_basis.mean(axis=0)
        self.ergodic = ErgodicController(
            self.basis,
            self.basis.weights(s.weights),
            brain.dynamics,
            ErgodicSettings(s.ergodic_horizon, s.ergodic_r, s.barrier_weight),
        )
        self.mpc = SeekingMPC(brain.dynamics, horizon=s.mpc_horizon, r=s.mpc_r)
        self.gamma = 0.0
        self.short_steps = 0
        self.n = len(self.basis.k)

    # -- active sensing: EID coefficients and trajectory statistics ---------------
    def eid(self, brain: Brain) -> np.ndarray:
        """Expected information density I(q) on the grid (Eq. 9), clipped at zero."""
        s = brain.settings
        g = self.gamma
        info = brain.mean + s.alpha * (np.sqrt(spread(brain.std, s.eid_spread) + g) - np.sqrt(g))
        return np.maximum(info, 0.0)

    def local_coefficients(self, brain: Brain, t: int) -> np.ndarray:
        self.ergodic.record(brain.grid.to_unit(brain.position))
        c_k = self.ergodic.predict(brain.state)
        if t < brain.settings.warmup:
            i_k = self.uniform
        else:
            density = self.eid(brain)
            total = density.sum()
            i_k = (density / total) @ self.grid_basis if total > 0 else self.uniform
        return np.concatenate([c_k, i_k])

    # -- the hybrid controller ---------------------------------------------------
    def decide(self, brain: Brain, t: int, averaged: np.ndarray | None) -> Decision:
        assert averaged is not None
        c_bar, i_bar = averaged[: self.n], averaged[self.n :]
        if t >= brain.settings.warmup:
            target = self.seeker.propose(brain, t)
            if target is not None:
                u = self.mpc(brain.state, brain.grid.to_unit(target))
                return Decision("seeking", u, target)
        mode = "warmup" if t < brain.settings.warmup else "sensing"
        return Decision(mode, self.ergodic.control(c_bar, i_bar))

    def after_move(self, brain: Brain, t: int, decision: Decision) -> None:
        s = brain.settings
        _, sd = brain.gp.predict(brain.position[None, :], return_std=True)
        self.gamma += float(spread(sd[0], s.eid_spread))
        if decision.mode != "seeking":
            self.short_steps = 0
            return
        step = float(np.hypot(*(brain.position - brain.positions[brain.id])))
        self.short_steps = self.short_steps + 1 if step < s.stuck_step else 0
        if self.short_steps >= s.stuck_count and hasattr(self.seeker, "mark_stuck"):
            self.seeker.mark_stuck(brain.position)
            self.short_steps = 0
