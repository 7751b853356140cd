"""What a robot believes of its peers' data: only what the world allows.

A peer with a valid certificate can still be broken or hostile, so a message that
decodes and validates is also checked for plausibility before it reaches the estimate:

* a sample's value lies in the sensor's range (:meth:`fieldsim.Scenario.sensor_range`),
  and so does a robot's own reading (a real body's sensor can break);
* a peer hands over only its own samples, one per iteration it has run, so all it has
  handed over by iteration t is at most t + 1 samples (in an asynchronous run, whose t
  counts ticks, one per ``per`` ticks, its fastest period; counted afresh when it rejoins,
  as it then sends them again);
* a source a peer declares counts only once the field backs it (in the simulation: the
  field handed out that id at that position to some robot);
* a gossip vector's elements lie within what the policy's coefficients can take
  (:func:`agent.policy.gossip_bounds`).

A message that fails is dropped whole and counted per sender as ``implausible``; one bad
member then costs the others at most its own data.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from swarm.link.transport import TransportStats
from swarm.wire.messages import Message


class SampleBudget:
    """Per peer, how many samples it has handed over; checks each new message."""

    def __init__(self, sensor_range: tuple[float, float] | None, stats: TransportStats) -> None:
        self.range = sensor_range
        self.stats = stats
        self._received: dict[int, int] = {}
        self.per = 1  # message times between two of a peer's steps, at the fastest

    def forget(self, peer: int) -> None:
        """``peer`` is a member again (rejoined, or back after being lost): it sends again."""
        self._received.pop(peer, None)

    def readable(self, value: float, robot: int) -> bool:
        """Whether ``robot``'s own reading is finite and in the sensor's range (counted as
        ``implausible`` if not): a broken sensor's is not taken, as a peer's is not."""
        ok = math.isfinite(value) and (self.range is None or self._in_range([value]))
        if not ok:
            self.stats.reject(robot, "implausible")
        return ok

    def _in_range(self, values) -> bool:
        return self.range[0] <= min(values) and max(values) <= self.range[1]

    def accept(self, peer: int, t: int, values: list[float]) -> bool:
        """Whether the samples ``peer`` handed this robot at iteration ``t`` are plausible;
        if so they are charged to it."""
        used = self._received.get(peer, 0)
        ok = used + len(values) <= t // self.per + 1
        if ok and self.range is not None and values:
            ok = self._in_range(values)
        if not ok:
            self.stats.reject(peer, "implausible")
            return False
        self._received[peer] = used + len(values)
        return True


def plausible_gossip(
    heard: Mapping[int, np.ndarray], bounds: np.ndarray | None, stats: TransportStats
) -> dict[int, np.ndarray]:
    """The neighbours' gossip vectors whose every element is within ``bounds`` (None: all);
    the others are dropped, counted per sender as ``implausible``."""
    if bounds is None:
        return dict(heard)
    kept = {}
    for j, x in heard.items():
        if np.all(np.abs(x) <= bounds):
            kept[j] = x
        else:
            stats.reject(j, "implausible")
    return kept


Claims = dict[tuple[int, tuple[float, float]], int]
"""Source claims: (id, position) -> the first peer (lowest id) that made it."""


def new_claims(got: Mapping[int, Message], known: Mapping[int, object]) -> Claims:
    """The sources the peers' ``sources`` messages declare that are not known yet."""
    claims: Claims = {}
    for j, msg in got.items():
        for i, p in zip(msg.body["ids"], msg.body["positions"], strict=True):
            if i not in known:
                claims.setdefault((i, p), j)
    return claims


def adopt_backed(
    claims: Claims,
    backed: Mapping,
    known: dict[int, tuple[float, float]],
    stats: TransportStats,
) -> None:
    """Adopt the claims the field's ``confirm_reply`` backs; each other one is a faulty or
    hostile peer's invention, dropped and counted against it as ``unconfirmed``."""
    yes = set(zip(backed["ids"], backed["positions"], strict=True))
    for (i, p), j in claims.items():
        if (i, p) in yes:
            known.setdefault(i, p)
        else:
            stats.reject(j, "unconfirmed")
