"""How long a robot waits for each peer: a budget per iteration, and a peer that keeps
using it up is treated as lost.

Every phase of an iteration waits for the peers up to a deadline, so a peer that holds
its token but stays silent, or sends each message just inside the deadline, would cost
every robot that deadline in every phase (a tester's 60 s stall gave 6 iterations in
60 s, and a 2.2 s delay per message 70 s for a 4 s run).  Here the waits for one peer
within one iteration add up to at most ``budget`` seconds: once it is spent, the robot
takes what that peer has sent and waits no more for it until the next iteration.  A
peer that spends its whole budget is ``late`` (counted once per iteration, against it);
late in ``limit`` iterations in a row it is treated as lost, and it takes part again
only once it announces a ``join`` (a restarted robot does).  So a slow peer costs the
others at most its budget per iteration, and at most ``limit`` budgets in all if it
never catches up.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

from swarm.link.transport import Transport, TransportStats
from swarm.wire.messages import Message


class Passthrough:
    """A transport's identity, counters and publish, for what stands between a brain and its
    transport's collect (this waiting budget, or agent.async_brain.Heard)."""

    def __init__(self, transport: Transport) -> None:
        self.transport = transport

    @property
    def robot_id(self) -> int:
        return self.transport.robot_id

    @property
    def stats(self) -> TransportStats:
        return self.transport.stats

    async def publish(self, msg: Message) -> None:
        await self.transport.publish(msg)


class Patience(Passthrough):
    """A transport's publish and collect, with a per-peer, per-iteration waiting budget."""

    def __init__(self, transport: Transport, budget: float, limit: int) -> None:
        super().__init__(transport)
        self.budget = budget
        self.limit = limit
        self._t: int | None = None
        self._spent: dict[int, float] = {}  # this iteration's waits, per peer
        self._streak: dict[int, int] = {}  # iterations in a row a peer was late

    def _next_iteration(self, t: int) -> None:
        """Close the last iteration's books: who was late, and who is lost for it."""
        if self._t is not None:
            late = {j for j, spent in self._spent.items() if spent >= self.budget}
            for j in set(self._streak) | late:
                self._streak[j] = self._streak.get(j, 0) + 1 if j in late else 0
                if self._streak[j] >= self.limit:
                    self.transport.lost(j)
                    self.stats.given_up += 1
                    self._streak[j] = 0
            self._streak = {j: n for j, n in self._streak.items() if n}
        self._t = t
        self._spent = {}

    async def collect(
        self, kind: str, t: int, r: int, peers: Iterable[int], timeout: float
    ) -> dict[int, Message]:
        """``transport.collect``, waiting for each peer at most what is left of its budget."""
        if t != self._t:
            self._next_iteration(t)
        peers = set(peers) - {self.robot_id}  # a robot is never late for itself
        patience = {j: self.budget - self._spent.get(j, 0.0) for j in peers}
        began = time.monotonic()
        got = await self.transport.collect(kind, t, r, peers, timeout, patience)
        elapsed = time.monotonic() - began  # bounds the charge if the transport ignored it
        for j in peers:
            before = self._spent.get(j, 0.0)
            self._spent[j] = before + min(patience.get(j, 0.0), elapsed)
            if before < self.budget <= self._spent[j]:
                self.stats.reject(j, "late")
        return got
