"""What a decision-making policy plugs into: the robot's view and its decision.

The brain owns communication, estimation and motion; a policy only turns the
robot's current view into a decision.  DIAS is one policy; the source-seeking
part of it is itself a plug-in (:class:`TargetProvider`), so another source
seeking module can be dropped into DIAS without copying it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from agent.brain import Brain




@dataclass(frozen=True)
class Decision:
    """The control to apply this iteration and why."""

    mode: str
    u: np.ndarray
    target: np.ndarray | None = None


class Policy(Protocol):
    """A robot's decision rule, driven by :class:`agent.brain.Brain` once per iteration."""

    name: str
    share_samples: str
    """``"cell"`` (DIAS: own samples go to the peer whose cell holds them) or ``"all"``
    (centralised baselines: every sample to every peer); the brain reads it, default cell."""

    def attach(self, brain: Brain) -> None:
        """Build per-robot state (controllers, counters) once, before the first iteration."""

    def local_coefficients(self, brain: Brain, t: int) -> np.ndarray | None:
        """The vector to average with the neighbours this iteration, or None for no gossip."""

    def decide(self, brain: Brain, t: int, averaged: np.ndarray | None) -> Decision:
        """Choose the control, given the swarm average of the gossiped vector."""

    def after_move(self, brain: Brain, t: int, decision: Decision) -> None:
        """Update internal state once the robot has moved."""


class TargetProvider(Protocol):
    """Source-seeking module: proposes where to seek, or None when there is nothing to seek."""

    name: str

    def propose(self, brain: Brain, t: int) -> np.ndarray | None:
        """A target position in metres inside the robot's cell, or None."""
