"""A field model defined outside the package: every source is a cone.

Source ``k`` contributes ``height_k * max(0, 1 - |q - position_k| / radius_k)``.
This file is the whole model; ``register(CONE)`` makes ``"model": "cone"``
scenario files load (tests/test_fieldsim/test_models.py).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from fieldsim.models import FieldModel, pair, positive


@dataclass(frozen=True)
class Cone:
    """A cone's apex position, its height and its base radius (m): its keys in a file."""

    position: tuple[float, float]
    height: float
    radius: float


def parse_cone(values: Mapping[str, Any]) -> Cone:
    return Cone(
        pair(values["position"], "position"),
        positive(values["height"], "height"),
        positive(values["radius"], "radius"),
    )


def cone_field(cones: tuple[Cone, ...]):
    apex = np.array([c.position for c in cones], dtype=float).reshape(-1, 2)
    height = np.array([c.height for c in cones], dtype=float)
    radius = np.array([c.radius for c in cones], dtype=float)

    def phi(points: ArrayLike) -> np.ndarray:
        q = np.asarray(points, dtype=float)
        d = np.linalg.norm(q[..., None, :] - apex, axis=-1)  # (..., K)
        return np.sum(height * np.maximum(0.0, 1.0 - d / radius), axis=-1)

    return phi


CONE = FieldModel(name="cone", source_type=Cone, parse=parse_cone, field=cone_field)
