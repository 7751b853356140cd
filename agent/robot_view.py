"""What a policy may see of its robot (agent.policy.RobotView), as the brain shows it."""

from __future__ import annotations

from types import MappingProxyType
from typing import Any


class BrainView:
    """The read-only :class:`~agent.policy.RobotView` a brain hands its policy: every
    attribute reads through to the brain, and the mutable ones are copies or read-only
    mappings, so a policy cannot change what the brain holds."""

    __slots__ = ("_b",)

    def __init__(self, brain: Any) -> None:  # an agent.brain.Brain (which imports this)
        self._b = brain

    id = property(lambda self: self._b.id)
    seed = property(lambda self: self._b.seed)
    settings = property(lambda self: self._b.settings)
    grid = property(lambda self: self._b.grid)
    dynamics = property(lambda self: self._b.dynamics)
    position = property(lambda self: self._b.position)
    state = property(lambda self: self._b.state.copy())
    positions = property(lambda self: MappingProxyType(self._b.positions))
    cell = property(lambda self: self._b.cell)
    mean = property(lambda self: self._b.mean)
    std = property(lambda self: self._b.std)
    model = property(lambda self: self._b.model)
    X = property(lambda self: self._b.samples.X)
    seen = property(lambda self: self._b.seen())
    y = property(lambda self: self._b.samples.y)
    own = property(lambda self: self._b.samples.X[self._b.samples.own])
    known = property(lambda self: MappingProxyType(self._b.known))
