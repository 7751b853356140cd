"""Sources confirmed from measurements alone (``-p confirm=measured``): what a real swarm,
with no field server to ask, can say.

A robot declares a source where its measurements have a peak (its own samples and
those its peers handed it, never ground truth; not the GP's estimate either, which
reverts to its prior away from data and so peaks wherever data ends):

* around the highest sample within ``confirm_radius`` r of the robot, a quadratic is
  fitted to the samples within r of it (at least 12); it must be well posed, curve down both ways
  by more than three standard errors of the fit, and peak within r/2 of that sample;
  both the fitted peak and that sample reach ``confirm_level``;
* the samples lie on every side of the fitted peak (no half-plane through it is empty
  of them): the peak is between measurements, not beyond them;
* at least ``confirm_samples`` of them are the robot's own (it has been there);
* no source it knows is within r of the peak (that one is found already).

The declared position is the fitted peak. A peer's declaration is adopted only where some
robot reported being (within r; the declarer must have measured there), and unless the
robot's data (its own samples and those handed to it) contradicts it: it has samples
within r of the claimed place, and none of them reaches the level. Each refused claim is
counted against its sender (``unconfirmed``), as the field's refusals are. A claim on a
robot's path where no one else has measured cannot be checked further, and is believed: a
hostile peer can make its neighbours think a source lies on its own path, which costs
them that place's search, not the places it never went (docs/ros2.md).

Ids are the robot's own: ``robot id * 2**32 + k`` for its k-th declaration, unique in the
swarm without asking anyone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from agent.policy import RobotView

MIN_FIT = 12
"""Samples a peak's quadratic is fitted to, at least: twice its six coefficients, so that
its residuals say how noisy the samples are (six would fit any six points exactly)."""
ID_STRIDE = 2**32
"""A robot's declarations are numbered from ``robot id * ID_STRIDE``."""


def surrounds(points: np.ndarray, centre: np.ndarray) -> bool:
    """Whether ``points`` lie on every side of ``centre``: the largest angle between two
    of them, seen from it, is below half a turn (a point on it counts as every side)."""
    offsets = points - centre
    if (np.hypot(offsets[:, 0], offsets[:, 1]) < 1e-9).any():
        return True
    angles = np.sort(np.arctan2(offsets[:, 1], offsets[:, 0]))
    gaps = np.diff(np.concatenate([angles, angles[:1] + 2 * np.pi]))
    return bool(gaps.max() < np.pi)


def fitted_peak(
    points: np.ndarray, values: np.ndarray, centre: np.ndarray, radius: float
) -> tuple[np.ndarray, float] | None:
    """The maximum of the quadratic fitted by least squares to ``values`` at ``points``
    (near ``centre``), and its value, if the fit is well posed, curves down both ways, and
    peaks within ``radius`` / 2 of ``centre``; else None."""
    d = (points - centre) / radius  # scaled, so the fit's conditioning means something
    if len(d) < MIN_FIT:
        return None
    a = np.column_stack([np.ones(len(d)), d[:, 0], d[:, 1], d[:, 0] ** 2, d[:, 0] * d[:, 1],
                         d[:, 1] ** 2])  # fmt: skip
    coef, _, rank, sv = np.linalg.lstsq(a, values, rcond=None)
    if rank < 6 or sv[-1] < 1e-3 * sv[0]:
        return None
    hessian = np.array([[2 * coef[3], coef[4]], [coef[4], 2 * coef[5]]])
    flattest, axes = np.linalg.eigh(hessian)
    # the curvature along the flattest axis must be below zero by three standard errors of
    # the fit (its residuals give them): noise on a flat saddle can curve down by chance
    e0, e1 = axes[:, -1]
    along = np.array([2 * e0 * e0, 2 * e0 * e1, 2 * e1 * e1])  # d(e' H e)/d(c3, c4, c5)
    spread = np.sum((a @ coef - values) ** 2) / (len(d) - 6)
    error = math.sqrt(spread * along @ np.linalg.inv(a.T @ a)[3:, 3:] @ along)
    if flattest[-1] + 3 * error >= 0:
        return None
    top = -np.linalg.solve(hessian, coef[1:3])
    if np.hypot(*top) > 0.5:
        return None
    value = coef[0] + coef[1:3] @ top + 0.5 * top @ hessian @ top
    return centre + top * radius, float(value)


class MeasuredSources:
    """Declares and checks sources from what ``view``'s robot has measured."""

    def __init__(self, view: RobotView) -> None:
        self.view = view
        self.count = 0

    def _near(self, points: np.ndarray, where: np.ndarray, radius: float) -> np.ndarray:
        return np.sum((points - where) ** 2, axis=1) <= radius**2

    async def detect(self, t: int) -> tuple[int, tuple[float, float]] | None:
        v, s = self.view, self.view.settings
        r, X, y = s.confirm_radius, v.X, v.y
        here = np.flatnonzero(self._near(X, v.position, r))
        if len(here) == 0:
            return None
        best = X[here[np.argmax(y[here])]]
        around = self._near(X, best, r)
        if int(self._near(v.own, best, r).sum()) < s.confirm_samples:
            return None
        found = fitted_peak(X[around], y[around], best, r)
        if found is None or min(found[1], y[around].max()) < s.confirm_level:
            return None  # the level is reached by a measurement, not only by the fit
        if not surrounds(X[around], found[0]):
            return None
        peak = found[0]
        known = np.array(list(v.known.values()), dtype=float).reshape(-1, 2)
        if len(known) and self._near(known, peak, r).any():
            return None
        self.count += 1
        return v.id * ID_STRIDE + self.count - 1, (float(peak[0]), float(peak[1]))

    async def confirm(
        self, t: int, ids: Sequence[int], positions: Sequence[tuple[float, float]]
    ) -> Mapping:
        """The claims made where a robot has been that the robot's data does not
        contradict."""
        v, s = self.view, self.view.settings
        X, y, seen, r = v.X, v.y, v.seen, s.confirm_radius
        backed = []
        for i, p in zip(ids, positions, strict=True):
            where = np.asarray(p, dtype=float)
            if not self._near(seen, where, r).any():
                continue  # no robot reported being there: nobody measured a peak there
            near = self._near(X, where, r)
            if not near.any() or y[near].max() >= s.confirm_level:
                backed.append((i, p))
        return {"ids": [i for i, _ in backed], "positions": [p for _, p in backed]}
