"""Source detection: a robot 'finds' a source when it is within a radius of it."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from fieldsim.models import Positioned

__all__ = ["detect"]


def detect(sources: Sequence[Positioned], position: ArrayLike, radius: float) -> int | None:
    """Index of the nearest source within ``radius`` (inclusive) of ``position``, else None.

    Ties go to the lower index so the answer is deterministic.
    """
    if not sources:
        return None
    p = np.asarray(position, dtype=float)
    if p.shape != (2,):
        raise ValueError(f"position must have shape (2,), got {p.shape}")
    centres = np.array([s.position for s in sources], dtype=float)
    dist = np.hypot(centres[:, 0] - p[0], centres[:, 1] - p[1])
    k = int(np.argmin(dist))
    return k if dist[k] <= radius else None
