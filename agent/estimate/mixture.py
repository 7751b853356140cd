"""Source-term estimation: the field as a sum of Gaussian sources, how many unknown.

Peaks of the GP mean are not sources when sources sit close together: two
sources 1.5-2 m apart make one merged peak or a peak and a shoulder, and three
in a row make a ridge whose maximum lies between them, more than the found
radius from each.  Here the mean is explained instead as declared sources
(positions known, weights free) plus new sources with free positions and
weights, all isotropic Gaussian densities of one typical variance, added one
at a time where the residual is largest (matching pursuit) and refined
together by least squares.  A source is added while the residual
still peaks above ``level``; each new source's position is a candidate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from agent.estimate.known_sources import fit_weights, gaussian_densities

PEAK_CAP = 4.0
"""A new source may peak at most this many times the largest value it explains."""


@dataclass(frozen=True)
class Sources:
    """A fitted mixture: new sources' ``positions`` (m x 2) and ``weights`` (m,), and the
    declared sources' fitted ``known_weights`` (k,)."""

    positions: np.ndarray
    weights: np.ndarray
    known_weights: np.ndarray

    def peaks(self, variance: float) -> np.ndarray:
        """Each new source's peak value, w / (2 pi variance)."""
        return self.weights / (2.0 * np.pi * variance)


def _refine(
    points: np.ndarray,
    values: np.ndarray,
    known: np.ndarray,
    known_w: np.ndarray,
    pos: np.ndarray,
    w: np.ndarray,
    variance: float,
    lo: np.ndarray,
    hi: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least squares of known weights, new positions and new weights, all at once;
    positions clipped to [lo, hi], weights to >= 0."""
    k, m = len(known), len(pos)

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return x[:k], x[k : k + 2 * m].reshape(m, 2), x[k + 2 * m :]

    known_g = gaussian_densities(points, known, variance) if k else np.zeros((len(points), 0))
    last: dict[str, np.ndarray] = {}

    def densities(x: np.ndarray) -> np.ndarray:
        """N(q; p_j, variance I) for the new positions in x, kept for the Jacobian at x."""
        if "x" not in last or not np.array_equal(last["x"], x):
            last["x"], last["g"] = x.copy(), gaussian_densities(points, unpack(x)[1], variance)
        return last["g"]

    def residuals(x: np.ndarray) -> np.ndarray:
        kw, _, nw = unpack(x)
        return known_g @ kw + densities(x) @ nw - values

    def jacobian(x: np.ndarray) -> np.ndarray:
        _, p, nw = unpack(x)
        g = densities(x)  # n x m
        d = (points[:, None, :] - p[None, :, :]) / variance  # n x m x 2
        dpos = (g * nw)[:, :, None] * d  # d/dp of w N(q; p, v I)
        return np.hstack([known_g, dpos.reshape(len(points), 2 * m), g])

    x0 = np.concatenate([known_w, pos.ravel(), w])
    lower = np.concatenate([np.zeros(k), np.tile(lo, m), np.zeros(m)])
    upper = np.concatenate([np.full(k, np.inf), np.tile(hi, m), np.full(m, np.inf)])
    x0 = np.clip(x0, lower, upper)
    if len(points) < len(x0):  # too few points to fit this many numbers: keep the start
        kw, p, nw = unpack(x0)
        return kw, p.copy(), nw
    # Trust-region least squares, unbounded, loose tolerances (1e-3 of 10 m is 1 cm), then
    # clipped to the bounds.  Not method="lm": scipy 1.17's MINPACK reads one element past
    # the end of its Jacobian copy (valgrind, docs/reproducibility.md), so its steps hung on
    # whatever lay next on the heap and the same run differed between processes.
    fit = least_squares(
        residuals, x0, jac=jacobian, method="trf", max_nfev=10, ftol=1e-3, xtol=1e-3
    )
    kw, p, nw = unpack(np.clip(fit.x, lower, upper))
    # A new source that left the map, or whose peak is far above anything in the data, has
    # run away to fit nothing; its value would hang on rounding (the fit is singular
    # there), which made runs differ between processes.  Drop it.
    _, raw, _ = unpack(fit.x)
    sane = np.all((raw >= lo) & (raw <= hi), axis=1) & np.isfinite(nw)
    sane &= nw / (2.0 * np.pi * variance) <= PEAK_CAP * max(float(np.max(values)), 0.0)
    return kw, p[sane].copy(), nw[sane]


def fit_sources(
    points: np.ndarray,
    values: np.ndarray,
    known: np.ndarray,
    variance: float,
    level: float,
    bounds: np.ndarray,
    start: np.ndarray | None = None,
    max_new: int = 8,
    fit_radius: float = 0.6,
) -> Sources:
    """Explain ``values`` (the GP mean at ``points``) by the ``known`` sources (k x 2) and
    new ones inside ``bounds`` ((x_lo, x_hi), (y_lo, y_hi)), each w N(q; p, variance I).

    New sources start from ``start`` (last iteration's positions, so the fit follows the
    estimate instead of starting over); one more is added at the largest residual while it
    exceeds ``level``, up to ``max_new``; the declared sources' weights start from their fit
    within ``fit_radius`` (:func:`~agent.estimate.known_sources.fit_weights`).  New
    sources that run off the map, whose peak falls below ``level``, or that sit within 0.3
    sigma of a declared or a stronger new one, are dropped."""
    known = np.asarray(known, dtype=float).reshape(-1, 2)
    values = np.asarray(values, dtype=float)
    bounds = np.asarray(bounds, dtype=float)
    lo, hi = bounds[:, 0], bounds[:, 1]
    known_w = fit_weights(points, values, known, variance, fit_radius)
    if len(values) == 0:  # a cell too small to hold a fitting point: nothing to explain
        return Sources(np.empty((0, 2)), np.zeros(0), known_w)
    pos = np.empty((0, 2)) if start is None else np.asarray(start, dtype=float).reshape(-1, 2)
    w = np.full(len(pos), level * 2.0 * np.pi * variance)
    if len(pos):
        known_w, pos, w = _refine(points, values, known, known_w, pos, w, variance, lo, hi)
    norm = 2.0 * np.pi * variance
    for _ in range(max_new):  # bounded: a source added and then dropped as a runaway
        if len(pos) >= max_new:
            break
        rest = values - gaussian_densities(points, known, variance) @ known_w
        if len(pos):
            rest -= gaussian_densities(points, pos, variance) @ w
        j = int(np.argmax(rest))
        if rest[j] <= level:
            break
        pos = np.vstack([pos, points[j]])
        w = np.append(w, rest[j] * norm)
        known_w, pos, w = _refine(points, values, known, known_w, pos, w, variance, lo, hi)
    keep = _distinct(pos, w / norm, known, level, 0.3 * np.sqrt(variance))
    return Sources(pos[keep], w[keep], known_w)


def _distinct(
    pos: np.ndarray, peak: np.ndarray, known: np.ndarray, level: float, radius: float
) -> np.ndarray:
    """Indices of the new sources above ``level`` that are not within ``radius`` of a
    declared source or of a stronger new source, strongest first."""
    keep: list[int] = []
    for i in np.argsort(-peak, kind="stable"):
        if peak[i] < level:
            continue
        taken = np.vstack([known, pos[keep]]) if keep else known
        if len(taken) and np.min(np.hypot(*(taken - pos[i]).T)) < radius:
            continue
        keep.append(int(i))
    return np.array(keep, dtype=int)
