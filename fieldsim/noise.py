"""Measurement noise that is a pure function of (seed, robot, iteration).

Each draw comes from its own generator seeded with
``SeedSequence([seed, robot, iteration])``, so a robot's noise at an iteration is
the same whatever order, process or thread asks for it. That keeps distributed
runs (robots in separate processes, measurements arriving in any order)
bit-for-bit reproducible and comparable with the in-process swarm.
"""

from __future__ import annotations

import math
import operator

import numpy as np

__all__ = ["measurement_noise"]


def measurement_noise(seed: int, robot: int, iteration: int, std: float) -> float:
    """Draw N(0, std^2) keyed by (seed, robot, iteration); never depends on call order.

    All three keys must be non-negative integers (a SeedSequence requirement).
    """
    key = []
    for name, value in (("seed", seed), ("robot", robot), ("iteration", iteration)):
        if isinstance(value, bool):
            raise TypeError(f"{name} must be an integer, got {value!r}")
        v = operator.index(value)
        if v < 0:
            raise ValueError(f"{name} must be >= 0, got {v}")
        key.append(v)
    std = float(std)
    if not (math.isfinite(std) and std >= 0):
        raise ValueError(f"std must be finite and >= 0, got {std}")
    if std == 0.0:
        return 0.0
    rng = np.random.default_rng(np.random.SeedSequence(key))
    return float(rng.normal(0.0, std))
