"""Scoring a run from the messages its robots published.

:class:`RunLog` is an observer: it sees every ``estimate`` and ``sources``
message, each robot's ``finish`` event with its transport's counters and the
``join`` of a robot restarted mid-run, whether from the memory bus or from a
recording, and computes the paper's metrics from them alone.  Ground truth
enters only at scoring time, through the scenario.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from agent.estimate.grid import Grid
from dias.disagreement import ConsensusLog
from fieldsim.scenario import Scenario
from swarm.link.transport import TransportStats
from swarm.wire.messages import (
    ESTIMATE,
    JOIN,
    RUN,
    SOURCES,
    InvalidMessage,
    Message,
    run_event_info,
    unpack_array,
    unpack_mask,
)


def wrmse(mean: np.ndarray, truth: np.ndarray) -> float:
    """Weighted RMSE: errors weighted by the normalised true field (the paper's metric)."""
    lo, hi = float(truth.min()), float(truth.max())
    weight = (truth - lo) / (hi - lo) if hi > lo else np.ones_like(truth)
    return float(np.sqrt(np.mean((mean - truth) ** 2 * weight)))


@dataclass
class Estimate:
    """What one robot's ``estimate`` message says about one iteration."""

    position: tuple[float, float]
    mode: str
    target: tuple[float, float] | None
    cell: np.ndarray  # bool mask over the grid
    mean: bytes  # float64, one per True in ``cell``
    decision_ms: float

    @classmethod
    def of(cls, msg: Message, grid: Grid) -> Estimate:
        """From a validated estimate message; InvalidMessage if its cell or mean do not fit
        the grid."""
        b = msg.body
        cell = unpack_mask(b["cell"], grid.n)
        unpack_array(b["mean"], int(cell.sum()))
        target = b["target"] and tuple(b["target"])
        return cls(
            tuple(b["position"]), b["mode"], target, cell, b["mean"], float(b["decision_ms"])
        )

    def mean_values(self) -> np.ndarray:
        return unpack_array(self.mean, int(self.cell.sum()))


def stitch(estimates: Mapping[int, Estimate], n: int) -> np.ndarray:
    """The swarm's estimate over ``n`` grid points: each robot's GP mean inside its own cell
    (robots in id order; 0 where no robot's cell reaches)."""
    mean = np.zeros(n)
    for robot in sorted(estimates):
        est = estimates[robot]
        mean[est.cell] = est.mean_values()
    return mean


MAX_DECLARATIONS = 100_000
"""Distinct declared ids a run's scoring tracks (a hostile robot's flood stops counting)."""


class RunLog:
    """Collects the per-iteration estimates and declarations of a swarm."""

    def __init__(
        self, n_robots: int, grid: Grid, truth: Scenario, by_position: bool = False, ticks: int = 1
    ) -> None:
        """``truth``: the run's scenario; a declaration counts only where its source is.
        With ``by_position`` (robots that confirm sources from their measurements, and
        number them themselves) it counts for the source within the found radius of it,
        and one near none is a false declaration.  ``ticks``: message times per iteration
        (an asynchronous run's ticks, agent.schedule; its iteration k is the ticks
        before (k + 1) ticks, and the swarm's estimate then each robot's latest)."""
        self.ticks = ticks
        self.n_robots = n_robots
        self.grid = grid
        self.truth = truth
        self.estimates: dict[int, dict[int, Estimate]] = defaultdict(dict)  # t -> robot -> est
        self.declared: dict[int, tuple[int, int, tuple[float, float]]] = {}  # id -> (t, robot, pos)
        self.traffic: dict[int, dict[str, int]] = {}  # robot -> its transport's counters
        self.consensus = ConsensusLog()
        self.joins: set[tuple[int, int]] = set()  # (robot, iteration it rejoined at)
        self.missing: set[int] = set()  # robots the swarm started without (--min-robots)
        self.by_position = by_position
        self.declarations: dict[int, bool] = {}  # declared id -> whether it is near a source

    def __call__(self, msg: Message) -> None:
        self.consensus(msg)
        if msg.kind == ESTIMATE:
            self.estimates[msg.t][msg.sender] = Estimate.of(msg, self.grid)
        elif msg.kind == SOURCES:
            for i, p in zip(msg.body["ids"], msg.body["positions"], strict=True):
                source = self._found(int(i), p)
                if source is None:  # "all 3 found in 1" was a lie
                    continue
                prev = self.declared.get(source)
                if prev is None or (msg.t, msg.sender) < prev[:2]:
                    self.declared[source] = (msg.t, msg.sender, tuple(p))
        elif msg.kind == JOIN and 0 <= msg.sender < self.n_robots:
            self.joins.add((msg.sender, msg.t))
        elif msg.kind == RUN and msg.body["event"] == "finish" and 0 <= msg.sender < self.n_robots:
            try:
                stats = run_event_info(msg).get("stats")
            except InvalidMessage:
                return
            if isinstance(stats, dict):
                self.traffic.setdefault(msg.sender, _counters(stats, self.n_robots))

    def _found(self, declared: int, where: tuple[float, float]) -> int | None:
        """The source a declaration found, or None."""
        if not self.by_position:
            return declared if self.truth.is_source(declared, where) else None
        source = self.truth.source_near(where)
        if len(self.declarations) < MAX_DECLARATIONS:
            self.declarations.setdefault(declared, source is not None)
        return source

    @property
    def iterations_run(self) -> int:
        return 1 + max(self.estimates) // self.ticks if self.estimates else 0

    def stitched_mean(self, t: int) -> np.ndarray:
        """The swarm estimate at iteration t: each robot's GP mean inside its own cell."""
        return stitch(self._at_iterations(t + 1)[t], self.grid.n)

    def _at_iterations(self, T: int) -> list[dict[int, Estimate]]:
        """Each robot's estimate at each iteration 0..T-1: the one of that iteration, or
        in an asynchronous run (``ticks`` > 1) each robot's latest by its end, found in
        one pass over the ticks."""
        if self.ticks == 1:
            return [self.estimates[t] for t in range(T)]
        out: list[dict[int, Estimate]] = []
        latest: dict[int, Estimate] = {}
        ticks = iter(sorted(self.estimates))
        tick = next(ticks, None)
        for t in range(T):
            while tick is not None and tick < (t + 1) * self.ticks:
                latest.update(self.estimates[tick])
                tick = next(ticks, None)
            out.append(dict(latest))
        return out

    def result(self, scenario: Scenario, max_iters: int) -> dict:
        """The scored run: iterations, success, WRMSE curve, paths and timings."""
        truth = scenario.field()(self.grid.points)
        T = self.iterations_run
        robots = range(self.n_robots)
        trajectories = [[list(scenario.robot_starts[r])] for r in robots]
        modes: list[list[str]] = [[] for _ in robots]
        targets: list[list] = [[] for _ in robots]
        decision_ms: list[list[float]] = [[] for _ in robots]
        for t in sorted(self.estimates):
            for r, est in sorted(self.estimates[t].items()):
                trajectories[r].append(list(est.position))
                modes[r].append(est.mode)
                targets[r].append(None if est.target is None else list(est.target))
                decision_ms[r].append(est.decision_ms)
        n_sources = len(scenario.sources)
        found_t = [
            self.declared[i][0] // self.ticks for i in range(n_sources) if i in self.declared
        ]
        all_found = len(found_t) == n_sources
        iterations = max(found_t) + 1 if all_found else max_iters
        paths = [
            float(np.sum(np.linalg.norm(np.diff(np.array(tr), axis=0), axis=1)))
            for tr in trajectories
        ]
        flat_ms = [x for row in decision_ms for x in row]
        return {
            "iterations": int(iterations),
            "all_found": bool(all_found),
            "iterations_run": T,
            "sources": [
                {
                    "id": i,
                    "position": list(src.position),
                    "found_at": self.declared[i][0] // self.ticks + 1
                    if i in self.declared
                    else None,
                    "found_by": self.declared[i][1] if i in self.declared else None,
                }
                for i, src in enumerate(scenario.sources)
            ],
            "wrmse": [wrmse(stitch(e, self.grid.n), truth) for e in self._at_iterations(T)],
            "path_length": paths,
            "trajectories": trajectories,
            "modes": modes,
            "targets": targets,
            "decision_ms_median": float(np.median(flat_ms)) if flat_ms else 0.0,
            "consensus": self.consensus.summary(),
            "traffic": {str(r): self.traffic[r] for r in robots if r in self.traffic},
            "robots_lost": [
                {"robot": r, "at": len(trajectories[r]) - 1}
                for r in robots
                if r not in self.traffic and not (r in self.missing and len(trajectories[r]) == 1)
            ],
            "robots_rejoined": [
                {"robot": r, "lost_at": self._last_seen(r, at), "at": at}
                for r, at in sorted(self.joins)
                if r not in self.missing
            ],
            "robots_missing": [
                {"robot": r, "joined_at": min((a for j, a in self.joins if j == r), default=None)}
                for r in sorted(self.missing)
            ],
            "timing": {"decision_ms": decision_ms},
            **(
                {
                    "declarations": {
                        "total": len(self.declarations),
                        "false": sum(not near for near in self.declarations.values()),
                    }
                }
                if self.by_position
                else {}
            ),
        }

    def _last_seen(self, robot: int, before: int) -> int:
        """The iteration after ``robot``'s last estimate before ``before`` (0 if none)."""
        seen = [t for t in self.estimates if t < before and robot in self.estimates[t]]
        return max(seen) + 1 if seen else 0


def _counters(stats: dict, n_robots: int) -> dict:
    """A robot's reported transport counters (swarm.link.transport.TransportStats), only the
    known names and only non-negative ints (``by_sender``: one per robot of the run), so a
    hostile report cannot bloat a result."""
    out: dict = {k: v for k in TransportStats.__dataclass_fields__ if _count(v := stats.get(k))}
    senders = stats.get("by_sender")
    if isinstance(senders, dict):
        ids = {str(j): j for j in range(n_robots)}
        out["by_sender"] = {ids[k]: v for k, v in sorted(senders.items()) if k in ids and _count(v)}
    return out


def _count(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**63
