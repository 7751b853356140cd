"""What a viewer shows, rebuilt from the messages of a run: one frame per iteration.

:class:`Scene` is fed the run's messages one by one, as a recorder hears them (the Zenoh
recorder, ``dias-sim --record`` or ``--view``), and turns them into frames and events for
dias.view.draw.  It trusts a message as ``dias-report`` does: decoded and validated against
the run's map and swarm size, on the key its sender publishes it under, the first of its
(robot, iteration), and within a small window of iterations around the frame being built,
so a hostile or far-future message cannot bloat it or move the picture.

A frame t is complete when every robot expected at t has published its estimate for t; a
robot that is two iterations behind the swarm is taken as lost and the frame goes out
without it.  The frames depend only on the messages' contents, not on their arrival order.

In an asynchronous run (``--sync async``) a message's time is a tick, ten to an iteration
(agent.schedule): iteration t's frame shows each robot's latest step by the end of t, as
the run's scoring does (dias.metrics), and goes out once every robot has stepped in t or
later, or the swarm is two iterations ahead; a slowed robot that did not step in t is
shown where its last step left it, not lost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from agent.estimate.grid import Grid
from agent.runinfo import RunInputs, agreed_inputs
from agent.schedule import ticks_per_iteration
from dias.metrics import Estimate, stitch, wrmse
from dias.sim import effective_scenario
from fieldsim.scenario import Scenario, ScenarioError
from swarm.wire import keys
from swarm.wire.messages import (
    ESTIMATE,
    FIELD,
    JOIN,
    RUN,
    SOURCES,
    InvalidMessage,
    Message,
    run_event_info,
    validate,
)

LAG = 2
"""A frame waits for a robot until the swarm is this many iterations ahead of it."""
KINDS = frozenset({ESTIMATE, SOURCES, JOIN, RUN})
"""The message kinds a scene reads; a recorder need not decode the others."""
INFO, WARNING = "info", "warning"


@dataclass(frozen=True)
class Robot:
    """One robot in a frame."""

    position: tuple[float, float]
    heading: float  # radians, the direction of its last move
    mode: str
    target: tuple[float, float] | None
    trail: tuple[tuple[float, float], ...]  # its start, then each iteration's position


@dataclass(frozen=True)
class Frame:
    """The swarm at the end of iteration ``t``."""

    t: int
    robots: dict[int, Robot]
    owner: np.ndarray  # per grid point, the robot whose cell holds it (-1: none reported)
    mean: np.ndarray  # the stitched GP mean, each robot's inside its own cell
    declared: dict[int, tuple[int, tuple[float, float]]]  # source id -> (robot, position)
    wrmse: float
    lost: tuple[int, ...]  # robots that dropped out at this frame


@dataclass(frozen=True)
class Event:
    """A line for the run's log: who, what, how serious; ``kind`` (one of :data:`EVENTS`)
    and ``robot`` say it for a program (the progress lines of dias.progress)."""

    level: str
    name: str
    text: str
    kind: EventKind | None = None
    robot: int | None = None


EventKind = Literal["scenario", "start", "declare", "all_found", "lost", "rejoin", "stop"]
EVENTS = get_args(EventKind)


def _event(kind: EventKind, robot: int, text: str, level: str = INFO) -> Event:
    return Event(level, _name(robot), text, kind, robot)


@dataclass(frozen=True)
class Setting:
    """What does not change during a run: the map, the truth, the grid."""

    scenario: Scenario
    inputs: RunInputs
    grid: Grid
    truth: np.ndarray


@dataclass
class Scene:
    """Frames and events of run ``run``, from its messages (see the module docstring)."""

    run: str
    setting: Setting | None = field(default=None, init=False)
    dropped: int = field(default=0, init=False)  # messages not believed
    _scenario: Scenario | None = field(default=None, init=False)
    _inputs: RunInputs | None = field(default=None, init=False)
    _starts: dict[int, RunInputs] = field(default_factory=dict, init=False)  # first per robot
    _next: int = field(default=0, init=False)  # the frame being built
    _pending: dict[int, dict[int, Estimate]] = field(default_factory=dict, init=False)
    _trails: dict[int, list[tuple[float, float]]] = field(default_factory=dict, init=False)
    # source id -> (iteration, robot, position) of its first declaration
    _declared: dict[int, tuple[int, int, tuple[float, float]]] = field(
        default_factory=dict, init=False
    )
    _lost: set[int] = field(default_factory=set, init=False)
    # robot -> the iteration it rejoins at
    _joins: dict[int, int] = field(default_factory=dict, init=False)
    _finished: set[int] = field(default_factory=set, init=False)
    # robots that said every source is found
    _done: set[int] = field(default_factory=set, init=False)
    _tick_of: dict[tuple[int, int], int] = field(default_factory=dict, init=False)
    _latest: dict[int, Estimate] = field(default_factory=dict, init=False)  # async: by robot

    @property
    def _ticks(self) -> int:
        """Message times an iteration: 1, or an async run's ticks (agent.schedule)."""
        return 1 if self.setting is None else ticks_per_iteration(self.setting.inputs.settings.sync)

    @property
    def iterations(self) -> int:
        """How many iterations the frames so far cover."""
        return self._next

    def wants(self, key: str) -> bool:
        """Whether the message on ``key`` may matter (decode only those)."""
        return keys.kind_of(self.run, key) in KINDS

    def feed(self, key: str, msg: Message) -> tuple[list[Frame], list[Event]]:
        """Take one message heard on ``key``; returns the frames it completes and its events.
        Kinds a scene does not read, and other runs' keys, are ignored, not counted."""
        if not self.wants(key):
            return [], []
        events: list[Event] = []
        try:
            believed = self._take(key, msg, events)
        except (InvalidMessage, ScenarioError, KeyError, TypeError, ValueError):
            believed = False
        if not believed:
            self.dropped += 1
            return [], []
        return self._emit(events), events

    def close(self) -> tuple[list[Frame], list[Event]]:
        """The frames still waiting for robots, at the end of the run, and their events."""
        events: list[Event] = []
        return self._emit(events, flush=True), events

    def _take(self, key: str, msg: Message, events: list[Event]) -> bool:
        if not keys.check_topic(self.run, key, msg):
            return False
        if msg.kind == RUN:
            return self._run_event(msg, events)
        s = self.setting
        if (
            s is None
            or not 0 <= msg.sender < s.inputs.n_robots
            or msg.t > s.inputs.max_iters * self._ticks
        ):
            return False
        msg = validate(msg, bounds=s.scenario.map, n_robots=s.inputs.n_robots)
        if msg.kind == ESTIMATE:
            return self._estimate(msg, s)
        if msg.kind == SOURCES:
            self._sources(msg, events)
        elif msg.kind == JOIN and self._joins.get(msg.sender) != msg.t:  # a repeat says nothing
            self._joins[msg.sender] = msg.t
            events.append(_event("rejoin", msg.sender, f"rejoins at iteration {msg.t + 1}"))
        return True

    def _run_event(self, msg: Message, events: list[Event]) -> bool:
        info, event = run_event_info(msg), msg.body["event"]
        if event == "scenario" and msg.sender == FIELD:
            if self._scenario is not None:
                return True  # the field repeats it for late joiners
            self._scenario = sc = Scenario.from_dict(info["scenario"], "scenario event")
            text = f"scenario {sc.name}: {len(sc.sources)} sources"
            events.append(Event(INFO, "field", text, "scenario"))
        elif event == "start" and msg.sender != FIELD:
            inputs = RunInputs.from_dict(info)
            if not 0 <= msg.sender < inputs.n_robots:
                return False
            self._starts.setdefault(msg.sender, inputs)
            agreed = agreed_inputs(self._starts)
            if agreed != self._inputs and self._next == 0 and not self._pending:
                self._inputs, self.setting = agreed, None  # not drawn yet: the majority's
            events.append(_event("start", msg.sender, f"starts ({inputs.policy})"))
        elif event == "finish" and self._inputs is not None and msg.sender != FIELD:
            if not 0 <= msg.sender < self._inputs.n_robots:
                return False
            self._finished.add(msg.sender)
            n = info.get("iterations")
            after = f" after {n} iterations" if isinstance(n, int) else ""
            events.append(_event("stop", msg.sender, f"stops{after}"))
        else:
            return False
        if self.setting is None and self._scenario is not None and self._inputs is not None:
            self._set_up(self._scenario, self._inputs)
        return True

    def _set_up(self, scenario: Scenario, inputs: RunInputs) -> None:
        n = inputs.n_robots
        if scenario.n_robots < n:
            raise ValueError("more robots than the scenario has starts")
        sc = effective_scenario(scenario.with_robots(n), inputs.settings)
        grid = Grid(sc.map, inputs.settings.grid_size)
        self.setting = Setting(sc, inputs, grid, sc.field()(grid.points))
        self._trails = {r: [tuple(map(float, sc.robot_starts[r]))] for r in range(n)}

    def _estimate(self, msg: Message, s: Setting) -> bool:
        t = msg.t // self._ticks
        if not self._next <= t <= self._next + LAG:
            return False
        at = self._pending.setdefault(t, {})
        if self._ticks == 1 and msg.sender in at:
            return False
        if self._ticks > 1:  # a robot may step twice in an iteration: the later step counts
            tick = self._tick_of.get((t, msg.sender), -1)
            if msg.t <= tick:
                return msg.t < tick  # an earlier step is believed and superseded; a repeat not
            self._tick_of[t, msg.sender] = msg.t
        at[msg.sender] = Estimate.of(msg, s.grid)
        return True

    def _sources(self, msg: Message, events: list[Event]) -> None:
        assert self.setting is not None
        for i, p in zip(msg.body["ids"], msg.body["positions"], strict=True):
            if not self.setting.scenario.is_source(i, p):  # made up, or not where it is
                continue
            prev, t = self._declared.get(int(i)), msg.t // self._ticks
            if prev is None or (t, msg.sender) < prev[:2]:
                self._declared[int(i)] = (t, msg.sender, (float(p[0]), float(p[1])))
            if prev is None:
                where = f"({p[0]:.2f}, {p[1]:.2f})"
                text = f"declares source {i} at {where} in iteration {t + 1}"
                events.append(_event("declare", msg.sender, text))
        if msg.body.get("done") and msg.sender not in self._done:
            self._done.add(msg.sender)
            events.append(_event("all_found", msg.sender, "sees every source found"))

    def _expected(self, t: int) -> set[int]:
        n = self.setting.inputs.n_robots if self.setting else 0
        return {
            r
            for r in range(n)
            if r not in self._finished and (r not in self._lost or self._joins.get(r, t + 1) <= t)
        }

    def _emit(self, events: list[Event], flush: bool = False) -> list[Frame]:
        frames: list[Frame] = []
        while self.setting is not None and self._pending:
            at = self._pending.get(self._next, {})
            ahead = max(self._pending) >= self._next + LAG
            if not (flush or ahead or (at and self._expected(self._next) <= self._heard(at))):
                break
            self._pending.pop(self._next, None)
            for r in at:
                self._tick_of.pop((self._next, r), None)
            if at:  # else the recorder heard nothing of this iteration
                frame = self._frame(self._next, at)
                frames.append(frame)
                events.extend(
                    _event("lost", r, f"lost: no estimate for iteration {frame.t + 1}", WARNING)
                    for r in frame.lost
                )
            self._next += 1
        return frames

    def _heard(self, at: dict[int, Estimate]) -> set[int]:
        """The robots whose estimate for the frame being built is known: those of ``at``,
        and in an async run also those that have stepped in a later iteration."""
        if self._ticks == 1:
            return set(at)
        return set(at).union(*(self._pending[k] for k in self._pending if k > self._next))

    def _frame(self, t: int, at: dict[int, Estimate]) -> Frame:
        s = self.setting
        assert s is not None
        if self._ticks > 1:  # each robot's latest step by the end of t
            self._latest.update(at)
            at = dict(self._latest)
        lost = tuple(sorted(self._expected(t) - set(at)))
        self._lost.update(lost)
        self._lost.difference_update(at)
        owner = np.full(s.grid.n, -1)
        robots: dict[int, Robot] = {}
        for r in sorted(at):
            est = at[r]
            owner[est.cell] = r
            trail = self._trails[r]
            trail.append(est.position)
            robots[r] = Robot(est.position, _heading(trail), est.mode, est.target, tuple(trail))
        mean = stitch(at, s.grid.n)
        declared = {i: (r, p) for i, (ti, r, p) in self._declared.items() if ti <= t}
        return Frame(t, robots, owner, mean, declared, wrmse(mean, s.truth), lost)


def _heading(trail: list[tuple[float, float]]) -> float:
    """The direction of the last move along ``trail`` (0 if it never moved)."""
    for i in range(len(trail) - 1, 0, -1):
        (x0, y0), (x1, y1) = trail[i - 1], trail[i]
        if x1 != x0 or y1 != y0:
            return math.atan2(y1 - y0, x1 - x0)
    return 0.0


def _name(robot: int) -> str:
    return f"robot {robot}"
