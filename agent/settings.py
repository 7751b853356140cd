"""What every robot of a run shares, whatever its policy.

A policy's own tunables (DIAS's beta, tau, alpha, the ergodic horizon...) are
its constructor parameters (:mod:`agent.policies`); these are the brain's:
the grid it estimates on, its GP settings, the gossip rounds, when it may
declare a source, and how long it waits for a peer.

``found_rule`` is where the paper and the authors' code disagree: the paper
declares a source when any sample lands within d of it, the authors' code
only while seeking it.  It defaults to the authors' so that iteration counts
compare (docs/algorithm.md).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, get_args

from agent.consensus import WEIGHTINGS, Weighting
from agent.estimate.gp import GPSettings
from agent.params import described, meaning, non_negative, one_of, parse_value, positive, whole
from agent.schedule import parse_slowed

DEFAULT_MAX_ITERS = 1000
MAX_CONSENSUS_ROUNDS = 256
"""Gossip rounds per phase; a phase uses rounds r = 1..t_c, and the wire allows r <= 1023
(swarm.wire.messages.MAX_ROUND) for the phases of one iteration together."""
"""The authors' iteration cap."""

FoundRule = Literal["authors", "paper"]
Stop = Literal["supervisor", "self"]
Neighbours = Literal["cells", "delaunay"]
Confirm = Literal["field", "measured"]
Sync = Literal["lockstep", "async"]
SYNCS = get_args(Sync)
CONFIRMS = get_args(Confirm)
FOUND_RULES = get_args(FoundRule)
STOPS = get_args(Stop)
NEIGHBOURS = get_args(Neighbours)


@dataclass(frozen=True)
class Settings:
    """A robot's run settings (map units are metres)."""

    meanings: ClassVar[dict[str, str]] = {
        "consensus_rounds": "gossip rounds t_c per iteration (0: no averaging)",
        "consensus_weights": "how neighbours are weighted: metropolis, or equal (the authors')",
        "neighbours": "who gossips: cells touching on the grid, or delaunay (the authors')",
        "grid_size": "grid points per axis for the estimate and the decisions",
        "found_rule": "who may declare: authors (a seeking robot) or paper (any sample)",
        "found_radius": "d, a source is found within this of it (m; default: the scenario's)",
        "confirm": "who confirms a source: the field (simulation), or measured (own data only)",
        "confirm_radius": "measured: a peak is declared within this of the robot (m)",
        "confirm_level": "measured: the estimate's peak must reach this",
        "confirm_samples": "measured: own samples needed within confirm_radius of the peak",
        "timeout": "how long a robot waits for a peer in one phase (s)",
        "gossip_timeout": "how long it waits for a neighbour's gossip in one round (s)",
        "peer_budget": "how long a robot waits for one peer in all of one iteration (s)",
        "late_limit": "iterations in a row a peer may use up its budget before it is lost",
        "stop": "the run ends when every source is found (supervisor) or the robots agree (self)",
        "stop_beta": "self-stop: the UCB coefficient of 'nothing is left'",
        "stop_level": "self-stop: the residual's UCB must be below this everywhere",
        "stop_radius": "self-stop: declared sources' surroundings within this are exempt (m)",
        "stop_cover": "self-stop: every point must be within this of a sample (m)",
        "stop_endgame": "self-stop: share of the cell unseen at which a robot covers the rest",
        "sync": "lockstep (every robot waits for its peers each iteration) or async (own rates)",
        "staleness": "async: a peer's state or sources older than this many periods are unused",
        "slowed": "async: robots whose control period is slowed, ROBOT:FACTOR,... (e.g. 2:3)",
        "period_spread": "async: the robots' periods spread by up to this share (drifting clocks)",
        "top_step": "a robot's longest step an iteration, m (none: the authors' uncapped model)",
    }

    consensus_rounds: int = 5
    consensus_weights: Weighting = "metropolis"  # or "equal", the authors' plain mean
    neighbours: Neighbours = "cells"  # cells touching on the grid, or "delaunay" (the authors')
    grid_size: int = 50
    gp: GPSettings = field(default_factory=GPSettings)
    found_rule: FoundRule = "authors"
    found_radius: float | None = None  # d; None: the scenario's
    # who says a source is there: the field server (the simulation's truth, the paper's
    # experiments), or the robot's own measurements (agent.measured_sources): a real swarm
    # has no field to ask
    confirm: Confirm = "field"
    confirm_radius: float = 0.4  # the paper's d
    confirm_level: float = 0.02
    confirm_samples: int = 3
    timeout: float = 5.0  # how long a robot waits for a peer in one phase, seconds
    # how long it waits for a neighbour's gossip in one round (None: ``timeout``); over
    # a lossy link a lost gossip message is never resent, so this bounds what each costs
    gossip_timeout: float | None = None
    # a slow or silent peer costs the others at most ``peer_budget`` seconds per iteration,
    # and one that uses it all up in ``late_limit`` iterations in a row is treated as lost
    # (it takes part again once it announces a join, as a restarted robot does)
    peer_budget: float = 2.0
    late_limit: int = 3
    # when the run ends: the supervisor says every source is found (the experiments'
    # stop), or the robots agree that nothing is left (``self``): in every cell, beyond
    # ``stop_radius`` of every declared source, every point is within ``stop_cover`` of a
    # sample and the UCB of the residual (the mean minus what the declared sources
    # explain) is below ``stop_level``; a DIAS robot then covers what is left unseen of
    # its cell, once at most ``stop_endgame`` of it is (before, ergodic sensing covers more)
    stop: Stop = "supervisor"
    stop_beta: float = 2.0
    stop_level: float = 0.1
    stop_radius: float = 0.5
    stop_cover: float = 1.5
    stop_endgame: float = 0.2
    # lockstep (the paper's), or each robot at its own rate on its peers' latest data
    # (agent.async_brain, agent.schedule)
    sync: Sync = "lockstep"
    staleness: float = 3.0
    slowed: str = ""
    period_spread: float = 0.1
    # a body's top speed in metres; without it the authors' model, whose bounds are on
    # the unit map, moves a robot L/10 times as far on a map of side L as on 10 m
    top_step: float | None = None

    def __post_init__(self) -> None:
        one_of("settings", "found_rule", self.found_rule, FOUND_RULES)
        one_of("settings", "confirm", self.confirm, CONFIRMS)
        positive("settings", confirm_radius=self.confirm_radius, confirm_level=self.confirm_level)
        whole("settings", 1, 10_000, confirm_samples=self.confirm_samples)
        one_of("settings", "consensus_weights", self.consensus_weights, WEIGHTINGS)
        one_of("settings", "neighbours", self.neighbours, NEIGHBOURS)
        whole("settings", 0, MAX_CONSENSUS_ROUNDS, consensus_rounds=self.consensus_rounds)
        whole("settings", 3, 400, grid_size=self.grid_size)
        positive("settings", timeout=self.timeout, peer_budget=self.peer_budget)
        whole("settings", 1, 10_000, late_limit=self.late_limit)
        one_of("settings", "stop", self.stop, STOPS)
        non_negative("settings", stop_beta=self.stop_beta, stop_radius=self.stop_radius)
        positive("settings", stop_level=self.stop_level, stop_cover=self.stop_cover)
        if not 0.0 <= self.stop_endgame <= 1.0:
            raise ValueError(f"settings: stop_endgame must be in [0, 1], got {self.stop_endgame!r}")
        one_of("settings", "sync", self.sync, SYNCS)
        if not (0.1 <= self.staleness <= 1000.0 and 0.0 <= self.period_spread <= 0.5):
            raise ValueError(
                "settings: staleness must be in [0.1, 1000], period_spread in [0, 0.5]"
            )
        parse_slowed(self.slowed)
        if self.found_radius is not None:
            positive("settings", found_radius=self.found_radius)
        if self.gossip_timeout is not None:
            positive("settings", gossip_timeout=self.gossip_timeout)
        if self.top_step is not None:
            positive("settings", top_step=self.top_step)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Settings:
        d = dict(d)
        gp = GPSettings(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in d.pop("gp", {}).items()}
        )
        return cls(gp=gp, **d)

    def described(self) -> list[tuple[str, Any, str]]:
        """(name as -p gives it, value, meaning) of every robot setting and GP setting."""
        top = [(n, getattr(self, n), meaning(Settings, n)) for n in self.names() if "." not in n]
        gp = [(f"gp.{n}", v, why) for n, v, why in described(self.gp)]
        return top + gp

    @staticmethod
    def names() -> list[str]:
        """The names ``-p`` reaches here: the robot settings, and the GP's with ``gp.``."""
        top = [f.name for f in dataclasses.fields(Settings) if f.name != "gp"]
        return top + [f"gp.{f.name}" for f in dataclasses.fields(GPSettings)]

    def with_overrides(self, assignments: Iterable[tuple[str, str]]) -> Settings:
        """Apply ``(name, raw value)`` pairs (``gp.max_iter`` reaches the GP settings)."""
        top: dict[str, Any] = {}
        gp: dict[str, Any] = {}
        for name, raw in assignments:
            if name not in self.names():
                raise ValueError(f"unknown setting {name!r}")
            if name.startswith("gp."):
                key = name.removeprefix("gp.")
                gp[key] = parse_value(raw, getattr(self.gp, key), name)
            else:
                top[name] = parse_value(raw, getattr(self, name), name)
        return dataclasses.replace(self, gp=dataclasses.replace(self.gp, **gp), **top)
