"""When each robot of an asynchronous run acts, and when it hears what a peer sent.

In ``--sync async`` a robot runs at its own control rate instead of waiting for its
peers every iteration.  Time is counted in ticks, :data:`TICKS` to a nominal control
period (one lockstep iteration); a message's ``t`` is the tick its sender published it at,
so messages of robots at different rates compare.

A :class:`Schedule`, drawn from the run's seed, fixes what real clocks leave to chance:

* robot i steps at ticks ``phase_i + k period_i``, and gossips t_c times a period (at its
  step, and evenly between): its period is the nominal one times its
  slow-down factor (``slowed``), spread by up to +-``spread`` (clocks that drift apart),
  and its phase is uniform in one period (robots that never started together);
* a message from i to j published at tick t is heard from tick ``t + latency`` on, the
  latency drawn per message from 1 to TICKS / 2 ticks (a network's delay and jitter).

So an asynchronous run is a pure function of its inputs: the in-process simulation steps
the robots in the order of their ticks, and a robot reads exactly the messages the
schedule lets it have heard (:meth:`Schedule.heard`).
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from swarm.link.loss import loss_hash

TICKS = 10
"""Ticks per nominal control period: the unit of an asynchronous run's time."""


def ticks_per_iteration(sync: str) -> int:
    """How many message times make one iteration: TICKS in an asynchronous run, else 1."""
    return TICKS if sync == "async" else 1


MAX_SLOW = 100.0
"""The largest slow-down factor a robot may be given."""


def parse_slowed(text: str, n_robots: int | None = None) -> dict[int, float]:
    """``"2:3,4:1.5"`` -> {2: 3.0, 4: 1.5}: robots whose control period is that many times
    the nominal one, each of the team of ``n_robots`` if given.  ValueError (one line) on
    anything else."""
    out: dict[int, float] = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        robot, sep, factor = item.partition(":")
        try:
            r, f = int(robot), float(factor)
        except ValueError:
            r, f = -1, float("nan")
        if not sep or r < 0 or not 1.0 <= f <= MAX_SLOW or r in out:
            raise ValueError(
                f"slowed: {item!r} is not ROBOT:FACTOR with a robot id once and a factor in "
                f"[1, {MAX_SLOW:g}] (e.g. 2:3)"
            )
        if n_robots is not None and r >= n_robots:
            raise ValueError(f"slowed: robot {r} is not in a team of {n_robots} (0-{n_robots - 1})")
        out[r] = f
    return out


@dataclass(frozen=True)
class Schedule:
    """Each robot's period and phase in ticks, and the seed of the messages' latencies."""

    periods: tuple[int, ...]
    phases: tuple[int, ...]
    seed: int

    @classmethod
    def seeded(
        cls, n_robots: int, seed: int, slowed: Mapping[int, float] | None = None, spread=0.1
    ) -> Schedule:
        """The schedule of a run of ``n_robots`` with ``seed`` (see the module docstring)."""
        rng = np.random.default_rng([seed, 0x5C4ED])
        slowed = slowed or {}
        periods = tuple(
            max(1, round(TICKS * slowed.get(i, 1.0) * (1 + spread * rng.uniform(-1, 1))))
            for i in range(n_robots)
        )
        phases = tuple(int(rng.integers(0, p)) for p in periods)
        return cls(periods, phases, seed)

    def latency(self, sender: int, receiver: int, t: int) -> int:
        """Ticks until ``receiver`` hears what ``sender`` published at ``t`` (>= 1: robots
        acting at the same tick do not hear each other)."""
        return 1 + loss_hash(self.seed, sender, receiver, "latency", t, 0) % (TICKS // 2)

    def heard(self, sender: int, receiver: int, t: int, now: int) -> bool:
        """Whether a message ``sender`` published at ``t`` has reached ``receiver`` by ``now``."""
        return t + self.latency(sender, receiver, t) <= now

    def events(self, until: int, rounds: int = 1) -> Iterator[tuple[int, int, bool]]:
        """(tick, robot, step) of every step (True), and of ``rounds`` - 1 gossip exchanges
        between two steps (False), before tick ``until``, by tick then robot id."""

        def of(i: int) -> Iterator[tuple[int, int, bool]]:
            p = self.periods[i]
            extra = sorted({p * m // rounds for m in range(1, rounds)} - {0})
            for t in range(self.phases[i], until, p):
                yield t, i, True
                yield from ((t + d, i, False) for d in extra if t + d < until)

        yield from heapq.merge(*(of(i) for i in range(len(self.periods))))


__all__ = ["TICKS", "Schedule", "parse_slowed", "ticks_per_iteration"]
