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
from typing import Any, Literal, Protocol, get_args

import numpy as np

from agent.control.dynamics import DoubleIntegrator
from agent.control.mpc import MpcSettings
from agent.estimate.gp import GPSettings
from agent.estimate.grid import Grid
from agent.settings import Settings
from swarm.wire.messages import MODES, Mode

Sharing = Literal["cell", "all"]
SHARING = get_args(Sharing)
"""``cell``: own samples go to the peer whose Voronoi cell holds them (DIAS);
``all``: every sample goes to every peer (the centralised baselines)."""

DECLARING_MODE: Mode = "seeking"
"""Under the default found rule (``authors``) a robot asks the field whether it is at a
source only in this mode: a policy that never seeks declares nothing."""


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
    def own(self) -> np.ndarray:
        """Where this robot measured itself (rows of ``X``), n x 2."""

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

    mode: Mode
    target: np.ndarray | None = None
    u: np.ndarray | None = None


class PolicyError(ValueError):
    """A policy broke the contract (a bad declaration or Decision); one line that names the
    policy and the value."""


def _point(value: Any) -> bool:
    """Whether ``value`` is two finite numbers."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return v.shape == (2,) and bool(np.all(np.isfinite(v)))


def check_policy(policy: Any) -> None:
    """What a policy declares, checked where it is built (before the first iteration)."""
    name = getattr(policy, "name", None)
    who = f"policy {name!r}" if isinstance(name, str) else f"policy {type(policy).__name__}"
    if not isinstance(name, str) or not name:
        raise PolicyError(f"{who}: 'name' must be a non-empty string, got {_short(name)}")
    for method in ("attach", "local_coefficients", "decide", "after_move"):
        if not callable(getattr(policy, method, None)):
            raise PolicyError(f"{who}: has no method {method}() (agent.policy.Policy)")
    sharing = getattr(policy, "share_samples", None)
    if sharing not in SHARING:
        raise PolicyError(
            f"{who}: share_samples must be one of {', '.join(SHARING)}, got {sharing!r}"
        )
    if not callable(getattr(policy, "model", None)):
        raise PolicyError(f"{who}: 'model' must be a factory of a model (e.g. GaussianProcess)")
    if not isinstance(getattr(policy, "mpc", None), MpcSettings):
        raise PolicyError(f"{who}: 'mpc' must be an agent.control.mpc.MpcSettings")


def decide(policy: Policy, view: RobotView, t: int, averaged: np.ndarray | None) -> Decision:
    """``policy.decide``, its Decision checked as it leaves the policy (PolicyError)."""
    decision = policy.decide(view, t, averaged)
    who = f"policy {policy.name!r} in iteration {t + 1}"
    if not isinstance(decision, Decision):
        raise PolicyError(
            f"{who}: decide() returned {_short(decision)}, not an agent.policy.Decision"
        )
    if decision.mode not in MODES:
        raise PolicyError(
            f"{who}: Decision mode {_short(decision.mode)} is not one of {', '.join(MODES)}"
        )
    for field in ("target", "u"):
        value = getattr(decision, field)
        if value is not None and not _point(value):
            raise PolicyError(f"{who}: Decision {field} {_short(value)} is not two finite numbers")
    return decision


def local_coefficients(policy: Policy, view: RobotView, t: int) -> np.ndarray | None:
    """``policy.local_coefficients``, checked: None, or a non-empty 1-d array of finite
    numbers (what gossip averages), else PolicyError."""
    local = policy.local_coefficients(view, t)
    if local is None:
        return None
    try:
        v = np.asarray(local, dtype=float)
    except (TypeError, ValueError):
        v = np.empty(0)
    if v.ndim != 1 or not len(v) or not np.all(np.isfinite(v)):
        raise PolicyError(
            f"policy {policy.name!r} in iteration {t + 1}: local_coefficients() must return None "
            f"or a 1-d array of finite numbers, got {_short(local)}"
        )
    return v


GOSSIP_LIMIT = 1e12
"""The largest magnitude of a gossiped element when a policy declares no bounds of its own:
it only keeps a neighbour's arithmetic finite (a value of 1e308 overflowed the controller)."""


def gossip_bounds(policy: Policy, view: RobotView, size: int) -> np.ndarray:
    """The largest magnitude each element of a neighbour's gossip vector may take: the
    policy's ``gossip_bounds(view)`` if it has that method (checked: ``size`` positive
    numbers, else PolicyError), else :data:`GOSSIP_LIMIT` throughout."""
    method = getattr(policy, "gossip_bounds", None)
    if method is None:
        return np.full(size, GOSSIP_LIMIT)
    try:
        bounds = np.asarray(method(view), dtype=float)
    except (TypeError, ValueError):
        bounds = np.empty(0)
    if bounds.shape != (size,) or not np.all(bounds > 0):  # NaN fails > 0
        raise PolicyError(
            f"policy {policy.name!r}: gossip_bounds() must return {size} positive numbers, "
            f"one per gossiped element, got {_short(bounds)}"
        )
    return np.minimum(bounds, GOSSIP_LIMIT)


def _short(value: Any) -> str:
    """``repr(value)`` cut to one short line, for an error message."""
    text = " ".join(repr(value).split())
    return text if len(text) <= 80 else text[:77] + "..."


class Policy(Protocol):
    """A robot's decision rule, driven once per iteration by :class:`agent.brain.Brain`."""

    name: str
    share_samples: Sharing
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
