"""A robot's data set: its own samples and those its peers handed it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class SampleSet:
    """A robot's data set: its own samples and those handed to it by peers."""

    points: list[tuple[float, float]] = field(default_factory=list)
    values: list[float] = field(default_factory=list)
    own: list[int] = field(default_factory=list)  # indices of own samples
    sent: dict[int, set[int]] = field(default_factory=dict)  # peer -> own indices sent
    keys: list[tuple[int, int, int]] = field(default_factory=list)  # (t, robot, k) measured

    def add(
        self, point: np.ndarray, value: float, own: bool, key: tuple[int, int, int] = (0, 0, 0)
    ) -> None:
        """``key`` (iteration, robot, index within the message) orders shared data canonically."""
        if own:
            self.own.append(len(self.values))
        self.points.append((float(point[0]), float(point[1])))
        self.values.append(float(value))
        self.keys.append(key)

    def canonical(self) -> np.ndarray:
        """Sample indices by key: the same order on every robot holding the same samples."""
        return np.array(sorted(range(len(self.keys)), key=self.keys.__getitem__), dtype=int)

    @property
    def X(self) -> np.ndarray:
        return np.array(self.points, dtype=float).reshape(-1, 2)

    @property
    def y(self) -> np.ndarray:
        return np.array(self.values, dtype=float)


def handed_to(robot: int, body: dict) -> tuple[list, list]:
    """The points and values of a samples message that are for ``robot`` (a sender hands
    each sample to one owner, or to every peer when all data is shared)."""
    mine = [k for k, j in enumerate(body["owners"]) if j == robot]
    return [body["points"][k] for k in mine], [body["values"][k] for k in mine]
