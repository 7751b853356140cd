"""DIAS+: DIAS that resolves sources hidden by a neighbour.

DIAS looks for potential sources among the peaks of the GP mean and ignores
every peak within 1 m of a declared source.  Peaks are not sources when
sources sit close together: two sources 1.5-2 m apart make one merged peak, or
a peak and a shoulder, and once one is declared the other is never a
candidate; three in a row make a ridge whose maximum lies between them, more
than the found radius from each, so seeking it finds nothing.  DIAS+ takes
its candidates from a source-term estimate instead
(:mod:`agent.estimate.mixture`): the mean near its cell explained as the
declared sources (the detector gives their exact positions) plus new Gaussian
sources, as many as the residual needs.  Each new source inside the cell is a
candidate, and only candidates within ``resolve_radius`` of a declared source
are ignored.  The expected information density is built on the residual of
the declared sources, so exploration is not drawn back to what is found.
Everything else, and every message, is DIAS's: it stays decentralised.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from scipy.ndimage import distance_transform_edt

from agent.estimate.acquisition import spread
from agent.estimate.known_sources import explained, fit_weights, known_positions
from agent.estimate.mixture import fit_sources
from agent.estimate.peaks import candidate_peaks
from agent.params import non_negative, positive, whole
from agent.policies.dias import DiasPolicy
from agent.policy import RobotView


class DiasPlusPolicy(DiasPolicy):
    """DIAS with candidates from a source-term estimate, and EID on the residual."""

    meanings: ClassVar[dict[str, str]] = {
        "resolve_radius": "estimated sources this close to a declared one are ignored (m)",
        "known_variance": "the variance of the Gaussian sources the mean is explained by (m^2)",
        "fit_radius": "declared sources' weights are fitted to the mean within this (m)",
        "source_level": "a new source is estimated while the residual peaks above this",
        "fit_margin": "the fit uses the mean within this of the cell (m)",
        "fit_stride": "the fit uses every n-th grid point per axis",
    }

    name = "dias_plus"

    def __init__(
        self,
        *,
        resolve_radius: float = 0.5,
        known_variance: float = 0.85,
        fit_radius: float = 0.6,
        source_level: float = 0.03,
        fit_margin: float = 0.0,
        fit_stride: int = 3,
        **dias: Any,
    ) -> None:
        """DIAS's parameters (``dias``), and: candidates within ``resolve_radius`` of a
        declared source are ignored (DIAS's ``found_ignore_radius`` is unused); sources
        are modelled as Gaussian densities of variance ``known_variance``, the declared
        ones' weights first fitted to the mean within ``fit_radius`` of them; a new
        source is estimated while the residual peaks above ``source_level``, from the
        mean at every ``fit_stride``-th grid point (per axis) within ``fit_margin`` of
        the cell.  ``stuck_radius`` defaults to the paper's found radius, 0.4 m: a robot
        that stalls while seeking has no source that near, or it would have declared it."""
        dias.setdefault("stuck_radius", 0.4)
        super().__init__(**dias)
        non_negative(self.name, resolve_radius=resolve_radius, fit_margin=fit_margin)
        positive(self.name, known_variance=known_variance, fit_radius=fit_radius)
        positive(self.name, source_level=source_level)
        whole(self.name, 1, fit_stride=fit_stride)
        self.resolve_radius = resolve_radius
        self.known_variance = known_variance
        self.fit_radius = fit_radius
        self.source_level = source_level
        self.fit_margin = fit_margin
        self.fit_stride = fit_stride

    def attach(self, view: RobotView) -> None:
        super().attach(view)
        self._cache: tuple | None = None
        self._sources = np.empty((0, 2))  # last iteration's estimate: the next fit's start
        s = view.grid.size
        sub = np.zeros((s, s), dtype=bool)
        sub[:: self.fit_stride, :: self.fit_stride] = True
        self._subsample = sub.ravel()
        self._spacing = tuple(view.grid.extent[::-1] / (s - 1))  # (dy, dx) of the image

    def tau(self, t: int) -> float:
        """DIAS's tau(t), but never below ``source_level``: past t = tau0 / tau_decay DIAS's
        threshold is negative and any bump qualifies, such as what a declared source's
        model leaves around it when its variance is not the modelled one."""
        return max(super().tau(t), self.source_level)

    def _explain(self, view: RobotView) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(declared positions, their fitted weights, the grid residual) for this
        iteration's mean; recomputed when the mean or the declared sources change."""
        known = known_positions(view.known)
        cached = self._cache
        if cached is None or cached[0] is not view.mean or not np.array_equal(cached[1], known):
            w = fit_weights(
                view.grid.points, view.mean, known, self.known_variance, self.fit_radius
            )
            residual = view.mean - explained(view.grid.points, known, w, self.known_variance)
            self._cache = (view.mean, known, w, residual)
        return self._cache[1], self._cache[2], self._cache[3]

    def estimate_sources(self, view: RobotView) -> np.ndarray:
        """Positions of the undeclared sources that explain the mean near the cell."""
        grid = view.grid
        outside = ~grid.as_image(view.cell)
        near = distance_transform_edt(outside, sampling=self._spacing) <= self.fit_margin
        use = near.ravel() & self._subsample
        known = known_positions(view.known)
        fit = fit_sources(
            grid.points[use],
            view.mean[use],
            known,
            self.known_variance,
            self.source_level,
            np.asarray(grid.bounds, dtype=float),
            start=self._sources,
            fit_radius=self.fit_radius,
        )
        self._sources = fit.positions
        return fit.positions

    def potential_source(self, view: RobotView, t: int) -> np.ndarray | None:
        """Of the residual's peaks and the estimated sources in the cell, the one with the
        highest residual LCB, if it exceeds tau(t)."""
        grid = view.grid
        known, weights, residual = self._explain(view)
        estimated = self.estimate_sources(view)
        nearest = np.argmin(
            np.sum((estimated[:, None, :] - grid.points[None, :, :]) ** 2, axis=-1), axis=1
        )
        found = np.vstack(
            [candidate_peaks(grid, residual, view.cell), estimated[view.cell[nearest]]]
        )
        return self.most_confident(
            view, t, found, lambda pts: explained(pts, known, weights, self.known_variance)
        )

    def ignore_radius(self) -> float:
        """Only the declared source itself: ``resolve_radius``."""
        return self.resolve_radius

    def eid(self, view: RobotView) -> np.ndarray:
        """The EID of Eq. 9 with the residual in place of the mean, unclipped."""
        g = self.gamma
        residual = self._explain(view)[2]
        return residual + self.alpha * (np.sqrt(spread(view.std, self.eid_spread) + g) - np.sqrt(g))
