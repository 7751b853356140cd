"""DIAS+: DIAS that resolves sources hidden by a found neighbour.

DIAS looks for potential sources among the peaks of the GP mean and ignores
every peak within 1 m of a declared source.  Two sources 1.5-2 m apart make one
merged peak, or a peak and a shoulder: once one is declared, the other is
never a candidate.  DIAS+ looks instead at the residual: the mean minus what
the declared sources explain (:mod:`agent.estimate.known_sources`; the
detector gives each declared source's exact position).  The hidden source is a
peak of its own there, and only peaks within ``resolve_radius`` of a declared
source (the source itself) are ignored.  The expected information density is
built on the residual too, so exploration is not drawn back to what is found.
Everything else, and every message, is DIAS's: it stays decentralised.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agent.estimate.acquisition import lcb, spread
from agent.estimate.known_sources import explained, fit_weights, known_positions
from agent.estimate.peaks import candidate_peaks
from agent.params import non_negative, positive
from agent.policies.dias import DiasPolicy
from agent.policy import RobotView


class DiasPlusPolicy(DiasPolicy):
    """DIAS on the residual of the declared sources."""

    name = "dias_plus"

    def __init__(
        self,
        resolve_radius: float = 0.5,
        known_variance: float = 0.85,
        fit_radius: float = 0.6,
        **dias: Any,
    ) -> None:
        """DIAS's parameters (``dias``), and: peaks of the residual within
        ``resolve_radius`` of a declared source are ignored (DIAS's ``found_ignore_radius``
        is unused); declared sources are modelled with variance ``known_variance``, their
        weights fitted to the mean within ``fit_radius`` of them."""
        super().__init__(**dias)
        non_negative(self.name, resolve_radius=resolve_radius)
        positive(self.name, known_variance=known_variance, fit_radius=fit_radius)
        self.resolve_radius = resolve_radius
        self.known_variance = known_variance
        self.fit_radius = fit_radius
        self._cache: tuple | None = None

    def _explain(self, view: RobotView) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(known positions, their fitted weights, the grid residual) for this iteration's
        mean; recomputed when the mean or the declared sources change."""
        known = known_positions(view.known)
        cached = self._cache
        if cached is None or cached[0] is not view.mean or not np.array_equal(cached[1], known):
            w = fit_weights(
                view.grid.points, view.mean, known, self.known_variance, self.fit_radius
            )
            residual = view.mean - explained(view.grid.points, known, w, self.known_variance)
            self._cache = (view.mean, known, w, residual)
        return self._cache[1], self._cache[2], self._cache[3]

    def potential_source(self, view: RobotView, t: int) -> np.ndarray | None:
        """The residual's admissible peak in the cell with the highest LCB above tau(t)."""
        known, weights, residual = self._explain(view)
        peaks = [p for p in candidate_peaks(view.grid, residual, view.cell) if self._free(view, p)]
        if not peaks:
            return None
        pts = np.array(peaks)
        mu, sd = view.model.predict(pts, return_std=True)
        mu = mu - explained(pts, known, weights, self.known_variance)
        bound = lcb(mu, sd, self.beta, self.lcb_spread)
        best = int(np.argmax(bound))
        return pts[best] if bound[best] > self.tau(t) else None

    def _free(self, view: RobotView, p: np.ndarray) -> bool:
        near_found = any(
            np.hypot(*(p - np.asarray(q))) < self.resolve_radius for q in view.known.values()
        )
        return not near_found and not any(
            np.hypot(*(p - q)) < self.stuck_radius for q in self.stuck
        )

    def eid(self, view: RobotView) -> np.ndarray:
        """The EID of Eq. 9 with the residual in place of the mean, unclipped."""
        g = self.gamma
        residual = self._explain(view)[2]
        return residual + self.alpha * (np.sqrt(spread(view.std, self.eid_spread) + g) - np.sqrt(g))
