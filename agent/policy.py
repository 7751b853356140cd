"""The contract between the brain and a decision-making policy, in one place.

A policy never sees the brain.  Each iteration it is handed a read-only
:class:`RobotView` (the estimate, the cell, the declared sources, the
positions) and returns a :class:`Decision`.  What it needs from the brain it
declares as class attributes instead of reaching in: the model the brain
fits (``model``), how the brain shares samples (``share_samples``) and the
seeking controller's settings (``mpc``).  Its tunables are plain-data
constructor parameters, stored under the same names, so ``-p`` reaches them
(:mod:`agent.params`).

DIAS's source-seeking module is itself a plug-in (:class:`TargetProvider`),
so another one can be dropped into DIAS without copying it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from agent.control.dynamics import DoubleIntegrator
from agent.control.mpc import MpcSettings
from agent.estimate.gp import GPSettings
from agent.estimate.grid import Grid
from agent.settings import Settings

SHARING = ("cell", "all")
"""``cell``: own samples go to the peer whose Voronoi cell holds them (DIAS);
``all``: every sample goes to every peer (the centralised baselines)."""


class Model(Protocol):
    """A regression model of the field: fitted to the robot's samples every iteration."""

    def fit(self, X: np.ndarray, y: np.ndarray) -> Model: ...

    def predict(self, P: np.ndarray, return_std: bool = False): ...


ModelFactory = Callable[[GPSettings], Model]
"""Builds a robot's model from the GP settings (e.g. the class ``GaussianProcess``)."""


class RobotView(Protocol):
    """What a policy sees of its robot, this iteration; read-only.

    Positions are in metres; ``state`` is the dynamics' state on the unit square.
    """

    @property
    def id(self) -> int:
        """This robot's id."""

    @property
    def seed(self) -> int:
        """The run's seed: key random draws on it (and on t) to keep a run a pure function
        of its inputs."""

    @property
    def settings(self) -> Settings:
        """The robot-level settings (grid, GP, found rule, consensus rounds, timeout)."""

    @property
    def grid(self) -> Grid:
        """The estimation and decision grid: ``points`` (n x 2), ``bounds``, unit scaling."""

    @property
    def dynamics(self) -> DoubleIntegrator:
        """The motion model."""

    @property
    def position(self) -> np.ndarray:
        """Current position."""

    @property
    def state(self) -> np.ndarray:
        """Current (px, py, vx, vy) on the unit square."""

    @property
    def positions(self) -> Mapping[int, np.ndarray]:
        """Every live robot's position at the start of this iteration, this one's included."""

    @property
    def cell(self) -> np.ndarray:
        """Boolean mask of the grid points in this robot's Voronoi cell."""

    @property
    def mean(self) -> np.ndarray:
        """The model's mean on the grid."""

    @property
    def std(self) -> np.ndarray:
        """The model's standard deviation on the grid."""

    @property
    def model(self) -> Model:
        """The fitted model: ``predict(P, return_std=True)`` at any points."""

    @property
    def X(self) -> np.ndarray:
        """The sample positions this robot holds (own and handed over), n x 2."""

    @property
    def y(self) -> np.ndarray:
        """The measured values at ``X``."""

    @property
    def seen(self) -> np.ndarray:
        """Every position any robot reported being at (where the swarm sampled), n x 2."""

    @property
    def known(self) -> Mapping[int, tuple[float, float]]:
        """Declared sources: id -> position."""


@dataclass(frozen=True)
class Decision:
    """What to do this iteration and why.

    ``u`` is a control to apply as it is (ergodic sensing).  Without one, the
    brain steers to ``target`` by its seeking MPC, or, without a target,
    holds its position.
    """

    mode: str
    target: np.ndarray | None = None
    u: np.ndarray | None = None


class Policy(Protocol):
    """A robot's decision rule, driven once per iteration by :class:`agent.brain.Brain`."""

    name: str
    share_samples: Literal["cell", "all"]
    model: ModelFactory
    mpc: MpcSettings

    def attach(self, view: RobotView) -> None:
        """Build per-robot state (controllers, counters) once, before the first iteration."""

    def local_coefficients(self, view: RobotView, t: int) -> np.ndarray | None:
        """The vector to average with the neighbours this iteration, or None for no gossip."""

    def decide(self, view: RobotView, t: int, averaged: np.ndarray | None) -> Decision:
        """Choose what to do, given the swarm average of the gossiped vector."""

    def after_move(self, view: RobotView, t: int, decision: Decision) -> None:
        """Update internal state once the robot has moved."""


class TargetProvider(Protocol):
    """DIAS's source-seeking module: where to seek this iteration, or None to explore."""

    name: str

    def propose(self, view: RobotView, t: int, peak: np.ndarray | None) -> np.ndarray | None:
        """A target in metres, or None.  ``peak`` is DIAS's potential source: the most
        confident peak in the cell whose lower confidence bound clears tau(t), or None."""
