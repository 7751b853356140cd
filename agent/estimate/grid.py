"""The estimation and decision grid, and the map <-> unit-square scaling.

The paper estimates and decides on a 50 x 50 grid over the 10 m map
(``linspace(0, 10, 50)`` on each axis).  The robot dynamics and the ergodic
basis work on the map scaled to the unit square, as the authors' code did, so
this module is the one place that converts between the two.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from swarm.wire.geometry import Bounds


@dataclass(frozen=True)
class Grid:
    """A ``size`` x ``size`` grid of points covering ``bounds``, row-major in y then x."""

    bounds: Bounds = ((0.0, 10.0), (0.0, 10.0))
    size: int = 50

    @cached_property
    def xs(self) -> np.ndarray:
        return np.linspace(self.bounds[0][0], self.bounds[0][1], self.size)

    @cached_property
    def ys(self) -> np.ndarray:
        return np.linspace(self.bounds[1][0], self.bounds[1][1], self.size)

    @cached_property
    def points(self) -> np.ndarray:
        """All grid points, shape (size*size, 2); index = iy * size + ix."""
        gx, gy = np.meshgrid(self.xs, self.ys)
        return np.column_stack([gx.ravel(), gy.ravel()])

    @property
    def n(self) -> int:
        return self.size * self.size

    @property
    def origin(self) -> np.ndarray:
        return np.array([self.bounds[0][0], self.bounds[1][0]])

    @property
    def extent(self) -> np.ndarray:
        return np.array(
            [self.bounds[0][1] - self.bounds[0][0], self.bounds[1][1] - self.bounds[1][0]]
        )

    def to_unit(self, p: np.ndarray) -> np.ndarray:
        """Map coordinates (metres) to the unit square."""
        return (np.asarray(p, dtype=float) - self.origin) / self.extent

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Unit-square coordinates to map coordinates (metres)."""
        return np.asarray(u, dtype=float) * self.extent + self.origin

    def as_image(self, values: np.ndarray) -> np.ndarray:
        """Grid values (n,) as a (size, size) image indexed [iy, ix]."""
        return np.asarray(values).reshape(self.size, self.size)
