"""An asynchronous run's seeded schedule, replayed by robots on a real network.

In process (dias.sim) the robots of ``--sync async`` take their steps and gossip exchanges
in the order of the seeded schedule (agent.schedule), and each reads what the schedule
lets it have heard.  Robots in their own processes reproduce that run when each waits,
before its event at tick t, until every peer has done all its events that the schedule
orders before (t, itself): events are ordered by tick, then robot id.  Nothing is waited
for that the schedule does not order first, so the robots never deadlock: the first
pending event in that order has everything it needs.

After each event a robot publishes a clock message: what it broadcast then, whom it sent
gossip, and whether the event was its last (it is done, and leaves).  Zenoh delivers the
kinds on separate subscriptions, in no order between them, so a receiver waits for each
message the clock names before it counts the event as heard.  Which of them the robot may
read at t is still the schedule's business (agent.async_brain.Heard); whom it counts as a
member follows the clocks, not liveliness, so that a robot that left after (s, j) is gone
for every later event, as in process.

A message the loss model drops (swarm.link.loss, a function of the message) is dropped in
both bodies and not waited for; one that does not come within the timeout otherwise stops
the robot with :class:`ReplayBroken`, naming what it waited for.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from agent.schedule import Schedule
from swarm.cliutil import RunFailed
from swarm.link.transport import Transport
from swarm.wire.messages import ADDRESSED_KINDS, CLOCK, CONSENSUS, PEER_KINDS, Message


class ReplayBroken(RunFailed):
    """A peer's message did not come: the replay cannot go on (one line, exit 1).  A replay
    needs every robot working, as a simulation does: one that names a message and does not
    send it stops the run."""


def events_of(schedule: Schedule, until: int, exchanges: int) -> dict[int, list[tuple[int, bool]]]:
    """Each robot's events before tick ``until``: (tick, whether a step or an exchange)."""
    out: dict[int, list[tuple[int, bool]]] = {i: [] for i in range(len(schedule.periods))}
    for t, i, step in schedule.events(until, exchanges):
        out[i].append((t, step))
    return out


class OnSchedule:
    """A robot's transport, as the seeded schedule orders the swarm's events: it records
    what the robot publishes in an event, waits for its peers' earlier events
    (:meth:`wait_for_peers`) and announces its own (:meth:`clock`).  Everything else is the
    wrapped transport's."""

    def __init__(
        self, transport: Transport, events: Mapping[int, list[tuple[int, bool]]], timeout: float
    ) -> None:
        self.transport = transport
        self.timeout = timeout
        self.events = events
        self._next = dict.fromkeys(events, 0)  # peer -> index of its first event not heard
        self._left: dict[int, int] = {}  # peer -> the tick of its last event
        self._kinds: set[str] = set()
        self._to: set[int] = set()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.transport, name)

    async def publish(self, msg: Message) -> None:
        if msg.kind in ADDRESSED_KINDS and msg.to is not None:
            self._to.add(msg.to)
        elif msg.kind in PEER_KINDS:
            self._kinds.add(msg.kind)
        await self.transport.publish(msg)

    def members(self, t: int) -> frozenset[int]:
        """Every robot but those whose last event came before this robot's at tick ``t``."""
        me = self.transport.robot_id
        return frozenset(j for j in self.events if not (self._left.get(j, t + 1), j) < (t, me))

    async def wait_for_peers(self, t: int) -> None:
        """Until each peer has done every event before (t, this robot), and every message it
        said it published in them has arrived."""
        me = self.transport.robot_id
        for j, events in self.events.items():
            while j != me and j not in self._left and self._next[j] < len(events):
                s = events[self._next[j]][0]
                if (s, j) >= (t, me):
                    break
                clock = await self._one(CLOCK, s, j)
                kinds = clock.body["kinds"]
                if any(k >= len(PEER_KINDS) for k in kinds):
                    raise ReplayBroken(f"robot {j}'s clock of tick {s} names unknown kinds {kinds}")
                sent = [PEER_KINDS[k] for k in kinds] + [CONSENSUS] * (me in clock.body["to"])
                for kind in sent:  # what the loss model drops is dropped here as in process
                    if self.transport.loss.keep(j, me, kind, s, 0):  # type: ignore[attr-defined]
                        await self._one(kind, s, j)
                if clock.body["last"]:
                    self._left[j] = s
                self._next[j] += 1

    async def clock(self, t: int, last: bool) -> None:
        """Announce this robot's event of tick ``t``: what it published, and if it was its
        last."""
        kinds = sorted(PEER_KINDS.index(k) for k in self._kinds)
        body = {"last": last, "kinds": kinds, "to": sorted(self._to)}
        self._kinds, self._to = set(), set()
        await self.transport.publish(Message(CLOCK, self.transport.robot_id, t, body=body))

    async def _one(self, kind: str, s: int, j: int) -> Message:
        got = await self.transport.inbox.gather(kind, s, 0, [j], self.timeout)  # type: ignore[attr-defined]
        if j not in got:
            raise ReplayBroken(
                f"replaying the schedule: robot {j}'s {kind} message of tick {s} did not come "
                f"within {self.timeout:g} s (a robot died, or a message was lost)"
            )
        return got[j]


__all__ = ["OnSchedule", "ReplayBroken", "events_of"]
