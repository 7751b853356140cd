"""Receiver-side bookkeeping shared by all transports.

Messages are stored by (kind, t, r) -> {sender: message} until collected, so the result of a
collect depends only on *which* messages arrived before the deadline, never on their order.
A tombstone (:meth:`Inbox.mark_lost`) records that a message is known not to come, so a
gather does not wait out its timeout for a message the loss model already dropped.

Single event loop only (no locks). From another thread (e.g. Zenoh callbacks) hand messages
over with ``loop.call_soon_threadsafe(inbox.put, msg)``.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Collection, Iterable

from swarm.link.transport import TransportStats
from swarm.wire.messages import Message

Key = tuple[str, int, int]


class _Lost:
    """Tombstone marker: the message for this (kind, t, r, sender) will not come."""

    __slots__ = ()

    def __repr__(self) -> str:
        return "LOST"


LOST = _Lost()


class Inbox:
    """Store, de-duplicate and gather messages for one robot.

    ``owner`` (our robot id) filters out our own messages and ones addressed to others, which
    a pub/sub network may still hand us. ``window``: a message whose t is older than the latest
    collected t minus ``window`` is stale; stored buckets that old are purged. ``ahead``: once
    a robot has collected, a message more than ``ahead`` iterations past the latest collected
    t is out of window and dropped: peers move in lockstep, a gather at a time, so only a
    flood sends that far ahead (before its first collect a robot counts as at iteration 0).
    Together they bound what an inbox holds.
    """

    def __init__(
        self,
        owner: int | None = None,
        stats: TransportStats | None = None,
        window: int = 2,
        ahead: int = 2,
    ) -> None:
        self.owner = owner
        self.stats = stats if stats is not None else TransportStats()
        self.window = window
        self.ahead = ahead
        self._buckets: dict[Key, dict[int, Message | _Lost]] = {}
        self._collected: dict[Key, frozenset[int]] = {}  # key -> peers that gather waited on
        self._waiters: dict[Key, set[asyncio.Event]] = {}
        self._latest_t: int | None = None
        self.clock: Callable[[], float] | None = None
        """What the deadlines are measured by (None: the event loop's time); a transport
        may stop it while the simulated world is away (swarm.transports.zenoh)."""

    # ------------------------------------------------------------------ intake

    def _is_stale(self, t: int) -> bool:
        return self._latest_t is not None and t < self._latest_t - self.window

    def is_ahead(self, t: int) -> bool:
        """Whether iteration t is past the window (a transport checks this before spending
        anything else on the message).  Before its first collect a robot is at iteration 0,
        and so is every peer."""
        return t > (self._latest_t or 0) + self.ahead

    def _slot(self, key: Key, sender: int) -> dict[int, Message | _Lost] | None:
        """Bucket to store into, or None (counted) if the entry is a duplicate, too late or
        too far ahead."""
        if self.is_ahead(key[1]):
            self.stats.reject(sender, "out_of_window")
            return None
        bucket = self._buckets.get(key)
        if bucket is not None and sender in bucket:
            self.stats.reject(sender, "duplicates")
            return None
        if self._is_stale(key[1]) or sender in self._collected.get(key, ()):
            # Too old, or a peer whose collect already gave up on it: useless now.
            self.stats.reject(sender, "stale")
            return None
        if bucket is None:
            bucket = self._buckets[key] = {}
        return bucket

    def put(self, msg: Message) -> bool:
        """Store a (validated) message; returns whether it was accepted.

        The first message per (kind, t, r, sender) wins; later ones count as duplicates.
        """
        if self.owner is not None and (
            msg.sender == self.owner or msg.to not in (None, self.owner)
        ):
            return False
        key = (msg.kind, msg.t, msg.r)
        bucket = self._slot(key, msg.sender)
        if bucket is None:
            return False
        bucket[msg.sender] = msg
        self.stats.delivered += 1
        self._notify(key)
        return True

    def mark_lost(self, kind: str, t: int, r: int, sender: int) -> None:
        """Record that ``sender``'s message for (kind, t, r) will not come (loss model)."""
        key = (kind, t, r)
        bucket = self._slot(key, sender)
        if bucket is None:
            return
        bucket[sender] = LOST
        self._notify(key)

    def _notify(self, key: Key) -> None:
        for event in self._waiters.get(key, ()):
            event.set()

    def wake(self) -> None:
        """Re-check every pending gather, e.g. after the set of live robots changed."""
        for events in self._waiters.values():
            for event in events:
                event.set()

    # ------------------------------------------------------------------ gather

    def _advance(self, t: int) -> None:
        if self._latest_t is not None and t <= self._latest_t:
            return
        self._latest_t = t
        for store in (self._buckets, self._collected):
            for key in [k for k in store if self._is_stale(k[1])]:
                del store[key]

    def resume_at(self, t: int) -> None:
        """Count as at iteration ``t - 2``, as a robot that joins a running swarm at ``t``
        (it waits for its peers at t - 1 first): what the peers send from then on is in the
        window, what they sent before is stale."""
        if t >= 2:
            self._advance(t - 2)

    async def gather(
        self,
        kind: str,
        t: int,
        r: int,
        peers: Iterable[int],
        timeout: float,
        alive: Callable[[], Collection[int]] | None = None,
        patience: dict[int, float] | None = None,
    ) -> dict[int, Message]:
        """Wait until each peer has a message, a tombstone, or is not in ``alive()``, or until
        ``timeout`` seconds; return the peers' messages ordered by sender id.

        ``patience``, in: the most seconds to wait for each peer in it; out: what each
        awaited peer cost (0 if its message was already there, else the wait until it came,
        was known gone or was given up), so that a caller can give a slow peer a budget
        across phases.  ``owner`` is never waited for (a robot does not
        receive its own broadcast).
        """
        key = (kind, t, r)
        wanted = frozenset(peers) - {self.owner}
        self._advance(t)
        clock = self.clock or asyncio.get_running_loop().time
        start = clock()
        deadline = start + max(0.0, timeout)
        give_up = {
            p: min(deadline, start + max(0.0, (patience or {}).get(p, timeout))) for p in wanted
        }
        cost: dict[int, float] = {}  # peer -> seconds until it was heard, known gone or given up
        gave_up = waited = False
        event = asyncio.Event()
        self._waiters.setdefault(key, set()).add(event)
        try:
            while True:
                event.clear()
                bucket = self._buckets.get(key, {})
                live = None if alive is None else alive()
                now = clock() if waited else start
                for p in wanted - cost.keys():
                    heard = p in bucket or (live is not None and p not in live)
                    if heard or now >= give_up[p]:
                        cost[p] = now - start
                        gave_up = gave_up or not heard
                if len(cost) == len(wanted):
                    break
                remaining = min(give_up[p] for p in wanted - cost.keys()) - now
                # On timeout the loop re-checks once more, then gives up.
                waited = True
                with contextlib.suppress(asyncio.TimeoutError):
                    await asyncio.wait_for(event.wait(), remaining)
        finally:
            waiters = self._waiters[key]
            waiters.discard(event)
            if not waiters:
                del self._waiters[key]
        self.stats.timeouts += gave_up
        if patience is not None:
            patience.update(cost)
        self._collected[key] = self._collected.get(key, frozenset()) | wanted
        bucket = self._buckets.get(key, {})
        # counted here, not on arrival: a robot is sent messages it never waits for (a
        # non-neighbour's gossip), and whether one of those arrives before the robot's last
        # report is timing, so only what it waited for counts, the same in every body
        self.stats.lost += sum(bucket.get(s) is LOST for s in wanted)
        return {s: m for s in sorted(wanted) if isinstance(m := bucket.get(s), Message)}

    def heard(self, kind: str, t: int) -> list[Message]:
        """Every stored message of ``kind`` (round 0) sent before ``t``, oldest first, and
        stored entries older than ``t`` minus the window purged: an asynchronous robot
        (agent.async_brain) reads what it has heard instead of gathering a round."""
        self._advance(t)
        got = [
            m
            for (k, mt, r), bucket in self._buckets.items()
            if k == kind and r == 0 and mt < t
            for m in bucket.values()
            if isinstance(m, Message)
        ]
        return sorted(got, key=lambda m: (m.t, m.sender))

    def pending(self) -> int:
        """Number of stored entries (messages and tombstones), for tests and diagnostics."""
        return sum(len(b) for b in self._buckets.values())
