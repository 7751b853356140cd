"""Points and rectangular maps, the one geometry every layer shares.

The wire validates positions against the map, the field checks its sources
and starts against it, and the robot's grid covers it; all three use these
names, so a map means the same thing everywhere.
"""

from __future__ import annotations

Point = tuple[float, float]
"""A position in metres, (x, y)."""

Bounds = tuple[tuple[float, float], tuple[float, float]]
"""A rectangular map in metres, ((xmin, xmax), (ymin, ymax))."""


def on_map(p: Point, bounds: Bounds) -> bool:
    """Whether ``p`` lies on the map, edges included."""
    (x0, x1), (y0, y1) = bounds
    return x0 <= p[0] <= x1 and y0 <= p[1] <= y1
