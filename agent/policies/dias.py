"""The DIAS policy: the paper's hybrid controller.

Each iteration after the warm-up the robot looks for a potential source in
its own Voronoi cell: the strict local maxima of the GP mean, refined, whose
lower confidence bound exceeds the decaying threshold tau(t), away from the
sources already declared and from the points where it got stuck.  The
source-seeking module (a :class:`~agent.policy.TargetProvider`) turns that
peak into a target, which the robot seeks by MPC (exploitation); with no
target it runs multi-robot ergodic control on the expected information
density (exploration).  DIAS_with_GMES differs from DIAS in its seeker alone.

Where the paper and the authors' code disagree the choice is a parameter:

=================  ========================  ========================  =========
parameter          paper                     authors' code             default
=================  ========================  ========================  =========
``lcb_spread``     ``var`` (mu - beta s^2)   ``std`` (mu - beta s)     ``std``
``eid_spread``     ``var`` (sqrt(s^2 + g))   ``std`` (sqrt(s + g))     ``std``
``weights``        ``paper`` (1+|k|^2)^-3/2  ``authors`` exp(-0.8|k|)  ``paper``
=================  ========================  ========================  =========

The spreads default to the authors' because their figures were made with them
(with ``var`` the LCB term is ~100x smaller and the threshold decides alone).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from typing import ClassVar, Literal

import numpy as np

from agent.control.basis import WEIGHTS, CosineBasis, Weights, density_coefficients
from agent.control.ergodic import ErgodicController, ErgodicSettings
from agent.control.mpc import MpcSettings
from agent.estimate.acquisition import SPREADS, Spread, beyond, gaps, lcb, spread, ucb
from agent.estimate.gp import GaussianProcess
from agent.estimate.grid import Grid
from agent.estimate.known_sources import known_positions, residual
from agent.estimate.peaks import authors_peaks, candidate_peaks
from agent.params import finite, non_negative, one_of, positive, whole
from agent.policy import GOSSIP_LIMIT, Decision, RobotView, TargetProvider


@lru_cache(maxsize=8)
def _grid_basis(grid: Grid, basis: CosineBasis) -> np.ndarray:
    """Basis values at the grid points in unit coordinates, shared by all robots."""
    values = basis.values(grid.to_unit(grid.points))
    values.setflags(write=False)
    return values


class PeakSeeker:
    """The paper's source-seeking module: seek the potential source itself."""

    name = "peak"

    def propose(self, view: RobotView, t: int, peak: np.ndarray | None) -> np.ndarray | None:
        return peak


class DiasPolicy:
    """Hybrid controller: LCB source identification, MPC seeking, ergodic active sensing."""

    meanings: ClassVar[dict[str, str]] = {
        "beta": "a peak is a potential source when mu - beta * spread clears tau(t)",
        "lcb_spread": "that spread: std (the authors') or var (the paper's)",
        "tau0": "the threshold tau(t) = tau0 - tau_decay * t, at t = 0",
        "tau_decay": "how fast tau(t) falls per iteration",
        "warmup": "iterations of pure exploration before any seeking",
        "found_ignore_radius": "peaks this close to a declared source are not candidates (m)",
        "stuck_step": "a seeking step shorter than this counts as stalled (m)",
        "stuck_count": "stalled steps in a row that mark the place stuck",
        "stuck_radius": "peaks this close to a stuck place are ignored (m)",
        "alpha": "the EID's weight of exploration (the spread term) against the mean",
        "eid_spread": "the EID's spread: std (the authors') or var (the paper's)",
        "modes": "cosine modes per axis of the ergodic basis",
        "weights": "the modes' weights lambda_k: paper (1+|k|^2)^-3/2 or authors exp(-0.8|k|)",
        "gamma_update": "when a sample's spread enters the EID: after_move, after_fit (authors)",
        "eid_scaling": "I_k as a density (density) or as the authors' unnormalised sum",
        "stale_ck": "gossip the c_k of the last sensing step, as the authors did",
        "peak_refine": "candidate peaks refined by a parabola, or found the authors' way",
    }

    name = "dias"
    share_samples = "cell"
    model = GaussianProcess

    def __init__(
        self,
        *,
        beta: float = 2.0,
        lcb_spread: Spread = "std",
        tau0: float = 0.15,
        tau_decay: float = 0.002,
        warmup: int = 5,
        found_ignore_radius: float = 1.0,
        stuck_step: float = 0.1,
        stuck_count: int = 3,
        stuck_radius: float = 0.1,
        alpha: float = 2.0,
        eid_spread: Spread = "std",
        modes: int = 10,
        weights: Weights = "paper",
        ergodic: ErgodicSettings = ErgodicSettings(),
        mpc: MpcSettings = MpcSettings(),
        seeker: TargetProvider | None = None,
        gamma_update: Literal["after_move", "after_fit"] = "after_move",
        eid_scaling: Literal["density", "authors"] = "density",
        stale_ck: bool = False,
        peak_refine: Literal["parabola", "authors"] = "parabola",
    ) -> None:
        """``beta``, ``lcb_spread``: the LCB mu - beta * spread; ``tau0``, ``tau_decay``: the
        threshold tau(t) = tau0 - tau_decay t; ``warmup``: iterations of pure exploration;
        ``found_ignore_radius``: peaks this close to a declared source are not candidates;
        a seeking step shorter than ``stuck_step`` ``stuck_count`` times running marks the
        position stuck, and peaks within ``stuck_radius`` of it are ignored; ``alpha``,
        ``eid_spread``: the EID's exploration weight and spread; ``modes`` x ``modes``
        cosine modes with ``weights`` lambda_k; ``seeker``: the source-seeking module
        (default: the peak itself).

        The last four reproduce how the authors ran DIAS (``--preset authors``;
        docs/algorithm.md measures each): ``gamma_update`` ``after_fit`` adds the spread
        at the latest sample after it is fitted, before the EID, instead of at the new
        position after the move; ``eid_scaling`` ``authors`` takes I_k as 0.0025 sum_q I(q)
        f_k(q), unclipped and not normalised to a density; ``stale_ck`` broadcasts the c_k
        of the robot's last sensing step; ``peak_refine`` ``authors`` is their candidate
        search (agent.estimate.peaks.authors_peaks)."""
        positive("dias", beta=beta, alpha=alpha)
        non_negative("dias", tau_decay=tau_decay, found_ignore_radius=found_ignore_radius)
        non_negative("dias", stuck_step=stuck_step, stuck_radius=stuck_radius)
        finite("dias", tau0=tau0)
        whole("dias", 0, warmup=warmup)
        whole("dias", 1, stuck_count=stuck_count)
        whole("dias", 1, 64, modes=modes)
        one_of("dias", "lcb_spread", lcb_spread, SPREADS)
        one_of("dias", "eid_spread", eid_spread, SPREADS)
        one_of("dias", "weights", weights, WEIGHTS)
        one_of("dias", "gamma_update", gamma_update, ("after_move", "after_fit"))
        one_of("dias", "eid_scaling", eid_scaling, ("density", "authors"))
        one_of("dias", "peak_refine", peak_refine, ("parabola", "authors"))
        if not isinstance(stale_ck, bool):
            raise ValueError(f"dias: stale_ck must be true or false, got {stale_ck!r}")
        self.beta = beta
        self.lcb_spread = lcb_spread
        self.tau0 = tau0
        self.tau_decay = tau_decay
        self.warmup = warmup
        self.found_ignore_radius = found_ignore_radius
        self.stuck_step = stuck_step
        self.stuck_count = stuck_count
        self.stuck_radius = stuck_radius
        self.alpha = alpha
        self.eid_spread = eid_spread
        self.modes = modes
        self.weights = weights
        self.ergodic = ergodic
        self.mpc = mpc
        self.seeker = seeker if seeker is not None else PeakSeeker()
        self.gamma_update = gamma_update
        self.eid_scaling = eid_scaling
        self.stale_ck = stale_ck
        self.peak_refine = peak_refine

    def tau(self, t: int) -> float:
        """The decaying source threshold tau(t)."""
        return self.tau0 - self.tau_decay * t

    def attach(self, view: RobotView) -> None:
        self.basis = CosineBasis(self.modes, (1.0, 1.0))
        self.grid_basis = _grid_basis(view.grid, self.basis)
        self.uniform = self.grid_basis.mean(axis=0)
        self.controller = ErgodicController(
            self.basis, self.basis.weights(self.weights), view.dynamics, self.ergodic
        )
        self.gamma = 0.0
        self.short_steps = 0
        self.stuck: list[np.ndarray] = []
        self.n = len(self.basis.k)
        self.fresh_ck: np.ndarray | None = None  # this iteration's c_k
        self.sensing_ck: np.ndarray | None = None  # the c_k of the last sensing step

    # -- potential source identification -------------------------------------------
    def potential_source(self, view: RobotView, t: int) -> np.ndarray | None:
        """The admissible peak of the cell with the highest LCB, if it exceeds tau(t)."""
        if self.peak_refine == "authors":
            found = authors_peaks(view.grid, view.mean, view.cell, view.model.predict)
        else:
            found = candidate_peaks(view.grid, view.mean, view.cell)
        return self.most_confident(view, t, found)

    def most_confident(
        self,
        view: RobotView,
        t: int,
        candidates: np.ndarray,
        explained: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> np.ndarray | None:
        """Of the admissible ``candidates``, the one with the highest LCB of the mean (less
        what ``explained`` accounts for), if that exceeds tau(t); else None."""
        peaks = [p for p in candidates if self._admissible(view, p)]
        if not peaks:
            return None
        pts = np.array(peaks)
        mu, sd = view.model.predict(pts, return_std=True)
        if explained is not None:
            mu = mu - explained(pts)
        bound = lcb(mu, sd, self.beta, self.lcb_spread)
        best = int(np.argmax(bound))
        return pts[best] if bound[best] > self.tau(t) else None

    def ignore_radius(self) -> float:
        """Candidates this close to a declared source are not potential sources."""
        return self.found_ignore_radius

    def _admissible(self, view: RobotView, p: np.ndarray) -> bool:
        r = self.ignore_radius()
        near_found = any(np.hypot(*(p - np.asarray(q))) < r for q in view.known.values())
        near_stuck = any(np.hypot(*(p - q)) < self.stuck_radius for q in self.stuck)
        return not (near_found or near_stuck)

    def endgame_gap(self, view: RobotView) -> np.ndarray | None:
        """With ``stop=self``: once at most ``stop_endgame`` of the cell is unseen and the
        seen part holds nothing credible (the residual's upper bound is below the stop
        level there, so no peak there is a source by the stop's own test), the nearest
        point not yet seen, so that the swarm can become sure it is done; None otherwise.
        Ergodic sensing alone leaves corners unseen for hundreds of iterations, and with
        tau(t) below zero DIAS seeks every bump of the mean; started earlier, this greedy
        cover slows the finds (paper3 trial 2: last find 170 against 49)."""
        s = view.settings
        if s.stop != "self":
            return None
        points = view.grid.points
        known = known_positions(view.known)
        region = beyond(points, view.cell, known, s.stop_radius)
        unseen = gaps(points, region, view.seen, s.stop_cover)
        seen = region & ~unseen
        if not unseen.any() or unseen.sum() > s.stop_endgame * region.sum():
            return None
        rest = residual(points, view.mean, known)
        if (
            seen.any()
            and float(np.max(ucb(rest[seen], view.std[seen], s.stop_beta))) >= s.stop_level
        ):
            return None
        candidates = points[unseen]
        return candidates[int(np.argmin(np.hypot(*(candidates - view.position).T)))]

    # -- active sensing: EID coefficients and trajectory statistics ---------------
    def eid(self, view: RobotView) -> np.ndarray:
        """Expected information density I(q) on the grid (Eq. 9), clipped at zero."""
        g = self.gamma
        info = view.mean + self.alpha * (
            np.sqrt(spread(view.std, self.eid_spread) + g) - np.sqrt(g)
        )
        return np.maximum(info, 0.0)

    def local_coefficients(self, view: RobotView, t: int) -> np.ndarray:
        if self.gamma_update == "after_fit" and t >= 1:
            _, sd = view.model.predict(view.position[None, :], return_std=True)
            self.gamma += float(spread(sd[0], self.eid_spread))
        self.controller.record(view.grid.to_unit(view.position))
        self.fresh_ck = self.controller.predict(view.state)
        c_k = self.fresh_ck
        if self.stale_ck and self.sensing_ck is not None:
            c_k = self.sensing_ck
        if t < self.warmup:
            i_k = self.uniform
        elif self.eid_scaling == "authors":
            i_k = 0.0025 * (self.eid(view) @ self.grid_basis)
        else:  # a probability density: clipped at zero and normalised
            i_k = density_coefficients(np.maximum(self.eid(view), 0.0), self.grid_basis)
        return np.concatenate([c_k, i_k])

    def gossip_bounds(self, view: RobotView) -> np.ndarray:
        """What the gossiped (c_k, I_k) can take: a coefficient of the orthonormal basis of
        a distribution or a time average is at most 1 / h_k in magnitude (|cos| <= 1);
        the authors' unnormalised I_k has no such bound (agent.policy.GOSSIP_LIMIT)."""
        limit = (1.0 + 1e-9) / self.basis.h
        i_limit = limit if self.eid_scaling == "density" else np.full(self.n, GOSSIP_LIMIT)
        return np.concatenate([limit, i_limit])

    # -- the hybrid controller ---------------------------------------------------
    def decide(self, view: RobotView, t: int, averaged: np.ndarray | None) -> Decision:
        assert averaged is not None
        c_bar, i_bar = averaged[: self.n], averaged[self.n :]
        if t >= self.warmup:
            gap = self.endgame_gap(view)
            if gap is not None:  # nothing credible where the swarm has been: look elsewhere
                return Decision("sensing", target=gap)
            target = self.seeker.propose(view, t, self.potential_source(view, t))
            if target is not None:
                return Decision("seeking", target=target)
        mode = "warmup" if t < self.warmup else "sensing"
        self.sensing_ck = self.fresh_ck
        return Decision(mode, u=self.controller.control(c_bar, i_bar))

    def after_move(self, view: RobotView, t: int, decision: Decision) -> None:
        if self.gamma_update == "after_move":
            _, sd = view.model.predict(view.position[None, :], return_std=True)
            self.gamma += float(spread(sd[0], self.eid_spread))
        if decision.mode != "seeking":
            self.short_steps = 0
            return
        step = float(np.hypot(*(view.position - view.positions[view.id])))
        self.short_steps = self.short_steps + 1 if step < self.stuck_step else 0
        if self.short_steps >= self.stuck_count:
            self.stuck.append(np.asarray(view.position, dtype=float).copy())
            self.short_steps = 0
