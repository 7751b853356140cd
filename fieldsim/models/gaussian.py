"""The ``gaussian`` field model: a weighted sum of isotropic 2-D Gaussian densities.

Each source contributes ``w * N(q; s, v I)``, a probability *density* (not a
unit-height bump), because that is what the authors' simulator measures; it is
why paper peaks are about 0.16-0.20 rather than about 1.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from fieldsim.checks import pair, positive
from fieldsim.models.interface import FieldModel

__all__ = ["MODEL", "GaussianField", "Source"]


@dataclass(frozen=True)
class Source:
    """One Gaussian source: centre, isotropic variance (m^2) and weight (its file keys)."""

    position: tuple[float, float]
    variance: float
    weight: float

    def __post_init__(self) -> None:
        # Normalise so that lists/numpy values compare and hash like tuples of floats.
        x, y = self.position
        object.__setattr__(self, "position", (float(x), float(y)))
        object.__setattr__(self, "variance", float(self.variance))
        object.__setattr__(self, "weight", float(self.weight))


class GaussianField:
    """phi(q) = sum_k w_k * N(q; s_k, v_k I), evaluated vectorised over points."""

    def __init__(self, sources: Sequence[Source]) -> None:
        self._sources = tuple(sources)
        for k, s in enumerate(self._sources):
            if not (math.isfinite(s.variance) and s.variance > 0):
                raise ValueError(f"source {k}: variance must be finite and > 0, got {s.variance}")
            if not math.isfinite(s.weight):
                raise ValueError(f"source {k}: weight must be finite, got {s.weight}")
        self._centres = np.array([s.position for s in self._sources], dtype=float).reshape(-1, 2)
        var = np.array([s.variance for s in self._sources], dtype=float)
        w = np.array([s.weight for s in self._sources], dtype=float)
        self._inv_two_var = 1.0 / (2.0 * var)
        self._scale = w / (2.0 * np.pi * var)

    @property
    def sources(self) -> tuple[Source, ...]:
        """The sources that make up the field, in index order."""
        return self._sources

    def __call__(self, points: ArrayLike) -> np.ndarray:
        """Field value at ``points`` of shape (..., 2); returns shape (...)."""
        q = np.asarray(points, dtype=float)
        if q.ndim == 0 or q.shape[-1] != 2:
            raise ValueError(f"points must have shape (..., 2), got {q.shape}")
        d2 = np.sum((q[..., None, :] - self._centres) ** 2, axis=-1)  # (..., K)
        return np.sum(self._scale * np.exp(-d2 * self._inv_two_var), axis=-1)

    def __repr__(self) -> str:
        return f"GaussianField({list(self._sources)!r})"


def parse_source(values: Mapping[str, Any]) -> Source:
    """A source from its file keys: position a point, variance and weight > 0."""
    return Source(
        pair(values["position"], "position"),
        positive(values["variance"], "variance"),
        positive(values["weight"], "weight"),
    )


MODEL = FieldModel(name="gaussian", source_type=Source, parse=parse_source, field=GaussianField)
