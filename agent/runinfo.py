"""What a robot tells observers about its run: the ``run`` start and finish messages.

A recording of a run must be enough to score it (``dias-report``), so each
robot announces the inputs it runs with and, at the end, what it did.  The
in-process runner writes the same messages, so both bodies record alike.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from agent.settings import Settings
from swarm.link.loss import LossModel
from swarm.link.transport import TransportStats
from swarm.wire.messages import Message, run_event


@dataclass(frozen=True)
class RunInputs:
    """What a run is a function of, besides its scenario: written by every robot when it
    starts, read back by the report, and the head of result.json."""

    policy: str
    settings: Settings
    max_iters: int
    n_robots: int
    seed: int
    loss: LossModel = field(default_factory=LossModel)
    policy_params: dict[str, Any] = field(default_factory=dict)  # every tunable, by -p name

    def to_dict(self) -> dict[str, Any]:
        return {
            "policy": self.policy,
            "policy_params": dict(self.policy_params),
            "settings": self.settings.to_dict(),
            "max_iters": self.max_iters,
            "n_robots": self.n_robots,
            "seed": self.seed,
            "loss": self.loss.to_dict(),
        }

    @classmethod
    def from_dict(cls, info: Any) -> RunInputs:
        """The inverse of :meth:`to_dict`, for untrusted input: ValueError (or KeyError,
        TypeError) when anything is off."""
        policy, max_iters, n, seed = (
            info["policy"],
            info["max_iters"],
            info["n_robots"],
            info["seed"],
        )
        if not isinstance(policy, str) or len(policy) > 64:
            raise ValueError("start event: bad policy")
        for v in (max_iters, n, seed):
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError("start event: bad count")
        if max_iters < 1 or n < 1:
            raise ValueError("start event: bad count")
        return cls(
            policy=policy,
            settings=Settings.from_dict(info["settings"]),
            max_iters=max_iters,
            n_robots=n,
            seed=seed,
            loss=LossModel.from_dict(info["loss"]),
            policy_params=_plain_params(info["policy_params"]),
        )


def _plain_params(d: Any) -> dict[str, Any]:
    """A small flat map of names to plain values, as :func:`agent.params.tunables` gives."""
    scalar = (bool, int, float, str, type(None))
    ok = isinstance(d, dict) and len(d) <= 256
    ok = ok and all(
        isinstance(k, str)
        and len(k) <= 64
        and (
            isinstance(v, scalar)
            or (isinstance(v, list) and len(v) <= 16 and all(isinstance(x, scalar) for x in v))
        )
        for k, v in d.items()
    )
    if not ok:
        raise ValueError("start event: bad policy_params")
    return dict(d)


def agreed_inputs(starts: Mapping[int, RunInputs]) -> RunInputs:
    """The inputs most robots announced in their start events (a tie: those of the lowest
    robot id among them), so that one faulty or hostile robot's start cannot decide how an
    observer reads the run."""
    votes: list[tuple[RunInputs, list[int]]] = []
    for robot in sorted(starts):
        for inputs, robots in votes:
            if inputs == starts[robot]:
                robots.append(robot)
                break
        else:
            votes.append((starts[robot], [robot]))
    return max(votes, key=lambda v: (len(v[1]), -v[1][0]))[0]


def start_event(robot: int, inputs: RunInputs, missing: Iterable[int] = ()) -> Message:
    """``missing``: the robots it went on without (dias-agent --min-robots)."""
    return run_event(robot, "start", {**inputs.to_dict(), "missing": sorted(missing)})


def missing_of(info: Mapping[str, Any], n_robots: int) -> list[int]:
    """The ``missing`` list of an untrusted start event ([] if none); ValueError if bad."""
    missing = info.get("missing", [])
    ok = isinstance(missing, list) and len(missing) <= n_robots
    if not ok or not all(type(r) is int and 0 <= r < n_robots for r in missing):
        raise ValueError("start event: bad missing")
    return sorted(set(missing))


def finish_event(robot: int, iterations: int, stats: TransportStats) -> Message:
    return run_event(
        robot, "finish", {"iterations": iterations, "stats": stats.as_dict()}, t=iterations
    )
