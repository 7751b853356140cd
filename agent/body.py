"""The contract between the brain and a robot's body, in one place.

A body is what the brain needs from a robot: where it is, what it measures there, how
it is told to move, and whether a source is there.  The brain decides; the body senses
and acts.  ``agent/bodies/sim.py`` is the simulated robot of the paper (the authors'
double integrator, and the field server's measurements and detections), and another
body (a ROS 2 robot, a hardware driver) is one file beside it, with the brain and the
policies unchanged.

The state is the controller's: ``(px, py, vx, vy)`` on the unit square the brain plans
on (:class:`agent.estimate.grid.Grid` maps it to metres), so a simulated body hands the
brain exactly the bits it stepped.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np


class Body(Protocol):
    """One robot's senses and motion, as the brain uses them each iteration."""

    @property
    def state(self) -> np.ndarray:
        """Where the robot is and how it moves: ``(px, py, vx, vy)`` on the unit square."""
        ...

    async def sense(self, t: int) -> float | None:
        """The measurement at the robot's position in iteration ``t``; None if there is
        none (the sensor did not answer, or the reading was refused)."""
        ...

    async def move(self, u: np.ndarray, target: np.ndarray | None) -> bool:
        """Apply the control ``u`` (unit square per step, finite) for one step; ``target``
        is where it steers (metres; None: here), for a body that takes goals.  It returns
        once the step is done (a real robot's: when it has reported where it got to).
        False if it did not move (its next state would not be finite): the brain then
        holds it."""
        ...

    def hold(self) -> None:
        """Stop where it is (the brain's control, or the state it led to, was not finite)."""
        ...

    async def detect(self, t: int) -> tuple[int, tuple[float, float]] | None:
        """A source found at the robot's position in iteration ``t``: (id, position in
        metres), or None."""
        ...

    async def confirm(
        self, t: int, ids: Sequence[int], positions: Sequence[tuple[float, float]]
    ) -> Mapping | None:
        """Which of the sources the peers declared (ids at positions, metres) are backed:
        ``{"ids": [...], "positions": [...]}`` of those, or None if it cannot tell now
        (asked again next iteration)."""
        ...

    def close(self) -> None:
        """Let go of what the body holds (a session, a driver), once, when the run ends."""
        ...
