"""Transport-independent ground truth: noisy measurements and source detection.

The network server wraps this; keeping the logic here lets the in-process swarm
and the distributed runtime share exactly the same truth for a given seed.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike

from fieldsim.detector import detect
from fieldsim.noise import measurement_noise
from fieldsim.scenario import Scenario

__all__ = ["GroundTruth"]


class GroundTruth:
    """Ground truth for one run: the scenario's field plus keyed noise for ``seed``."""

    def __init__(self, scenario: Scenario, seed: int) -> None:
        self.scenario = scenario
        self.seed = int(seed)
        self._field = scenario.field()

    @property
    def n_sources(self) -> int:
        """Number of sources in the scenario."""
        return len(self.scenario.sources)

    def measure(self, position: ArrayLike, robot: int, iteration: int) -> float:
        """Field value at ``position`` plus the noise keyed by (seed, robot, iteration)."""
        p = np.asarray(position, dtype=float)
        if p.shape != (2,):
            raise ValueError(f"position must have shape (2,), got {p.shape}")
        noise = measurement_noise(self.seed, robot, iteration, self.scenario.noise_std)
        return float(self._field(p)) + noise

    def detect(self, position: ArrayLike) -> tuple[int, tuple[float, float]] | None:
        """(source index, exact source position) if within found_radius, else None."""
        k = detect(self.scenario.sources, position, self.scenario.found_radius)
        return None if k is None else (k, self.scenario.sources[k].position)

    def all_found(self, ids: Iterable[int]) -> bool:
        """True when ``ids`` covers every source index (extra or repeated ids are ignored)."""
        return set(range(self.n_sources)) <= {int(i) for i in ids}
