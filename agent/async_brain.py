"""The brain of ``--sync async``: each robot at its own rate, on its peers' latest data.

:class:`AsyncBrain` is :class:`agent.brain.Brain` with two things swapped.  Where a
lockstep robot waits for every peer's message of the same iteration, it reads what it has
heard (:class:`Heard`): each peer's latest state and sources message, if at most
``staleness`` periods old, and every samples message not taken yet.  And instead of t_c
lockstep gossip rounds an iteration it makes t_c push-sum exchanges a period of its own
(agent.pushsum): one at its step, on its new local value, the others between steps.
Everything else, the cells, the hand-off, the estimate, the policy, the body, is the
lockstep brain's.

A message's ``t`` is the tick it was sent at (agent.schedule); the policy is given the
robot's own step count, as a lockstep robot's iteration.  With a :class:`Schedule` the
robot reads exactly what the schedule lets it have heard, so a run is a pure function of
its inputs; without one (a real robot on its own clock) it reads whatever has arrived.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Iterable

import numpy as np

from agent.brain import Brain
from agent.patience import Passthrough
from agent.pushsum import PushSum, plausible_share
from agent.replay import OnSchedule
from agent.schedule import TICKS, Schedule, parse_slowed
from agent.settings import Settings
from swarm.link.transport import Transport
from swarm.wire.messages import CONSENSUS, SAMPLES, SOURCES, InvalidMessage, Message, pack_array
from swarm.wire.messages import unpack_array as unpack


class Heard(Passthrough):
    """What a robot has heard by tick ``now``, in place of lockstep's gather (the brain's
    ``patience``): ``collect`` returns at once, never waits."""

    def __init__(self, transport: Transport, staleness: int, schedule: Schedule | None) -> None:
        super().__init__(transport)
        self.staleness = staleness
        self.schedule = schedule
        self.now = 0
        self._taken: set[tuple[int, int]] = set()  # samples messages taken: (sender, t)

    def heard(self, kind: str, peers: Iterable[int]) -> list[Message]:
        """The messages of ``kind`` from ``peers`` that have reached this robot, oldest first."""
        me, peers = self.robot_id, set(peers)
        got = self.transport.inbox.heard(kind, self.now)  # type: ignore[attr-defined]
        return [
            m
            for m in got
            if m.sender in peers
            and (self.schedule is None or self.schedule.heard(m.sender, me, m.t, self.now))
        ]

    async def collect(
        self, kind: str, t: int, r: int, peers: Iterable[int], timeout: float
    ) -> dict[int, Message]:
        """Samples: every one not taken yet, merged per sender; any other kind: each peer's
        latest, if at most ``staleness`` ticks old."""
        if kind == SAMPLES:
            return self._samples(peers)
        if kind == SOURCES:  # also of a robot that has finished since: it found the last
            peers = set(range(self.transport.n_robots)) - {self.robot_id}  # type: ignore[attr-defined]
        latest: dict[int, Message] = {}
        for m in self.heard(kind, peers):
            if self.now - m.t <= self.staleness:
                latest[m.sender] = m
        return dict(sorted(latest.items()))

    def _samples(self, peers: Iterable[int]) -> dict[int, Message]:
        new: dict[int, list[Message]] = {}
        for m in self.heard(SAMPLES, peers):
            if (m.sender, m.t) not in self._taken:
                self._taken.add((m.sender, m.t))
                new.setdefault(m.sender, []).append(m)
        window = self.transport.inbox.window  # type: ignore[attr-defined]
        self._taken = {(j, t) for j, t in self._taken if self.now - t <= window}  # else purged
        out = {}
        for j, msgs in sorted(new.items()):
            body = {
                key: [v for m in msgs for v in m.body[key]]
                for key in ("points", "values", "owners")
            }
            body["complete"] = all(m.body.get("complete", False) for m in msgs)
            out[j] = Message(SAMPLES, j, msgs[-1].t, body=body)
        return out


def exchanges(settings: Settings) -> int:
    """Push-sum exchanges a robot makes a period: t_c (at least the step's own)."""
    return max(1, settings.consensus_rounds)


def async_window(settings: Settings, schedule: Schedule | None) -> int:
    """Ticks an asynchronous robot's inbox keeps messages for, and accepts them ahead of
    its last step: the staleness bound, and the slowest robot's period and a period more
    (a fast peer publishes that far ahead of a slow robot's last step)."""
    factors = parse_slowed(settings.slowed).values()
    slowest = max(schedule.periods) if schedule else round(max(factors, default=1) * 1.5 * TICKS)
    return round(settings.staleness * TICKS) + slowest + TICKS


class AsyncBrain(Brain):
    """A robot of ``--sync async`` (see the module docstring)."""

    def __init__(self, *args, schedule: Schedule | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        s = self.settings
        self.staleness = round(s.staleness * TICKS)
        self.patience = Heard(self.transport, self.staleness, schedule)  # type: ignore[assignment]
        self.pushsum = PushSum(keep=self.staleness)
        self.budget.per = max(1, int(TICKS * (1 - s.period_spread)))  # a peer's fastest pace
        self.exchanges = exchanges(s)
        self.steps = 0
        self._local: np.ndarray | None = None

    def step_of(self, t: int) -> int:
        return self.steps

    async def run(self, max_iters: int, start: int = 0, period: float = 0.0) -> int:
        """On the wall clock, as a real robot: a step every ``period`` seconds times this
        robot's slow-down, t_c push-sum exchanges a period, a tick being a tenth of
        ``period`` since the start; until the supervisor says every source is found or tick
        ``max_iters`` x TICKS.  With ``period`` 0 and an :class:`agent.replay.OnSchedule`
        transport, the events of the seeded schedule instead (:meth:`replay`).  Returns
        the iterations run to."""
        if start:
            raise ValueError("--sync async takes no --rejoin")
        if period <= 0:
            return await self.replay(max_iters)
        mine = period * parse_slowed(self.settings.slowed).get(self.id, 1.0)
        loop = asyncio.get_running_loop()
        began = loop.time()

        def tick() -> int:
            return int((loop.time() - began) / period * TICKS)

        k = 0
        while True:
            await asyncio.sleep(began + k * mine - loop.time())
            if tick() >= max_iters * TICKS:
                break
            if await self.iterate(tick()):
                self.over = True
                break
            for m in range(1, self.exchanges):
                await asyncio.sleep(began + (k + m / self.exchanges) * mine - loop.time())
                await self.gossip(tick())
            # a step that overran its period is not made up in a burst: the next one waits
            # for its slot, as a fixed-rate controller does (and a peer's pace stays credible)
            k = max(k + 1, math.ceil((loop.time() - began) / mine))
        return min(max_iters, tick() // TICKS + 1)

    async def replay(self, max_iters: int) -> int:
        """This robot's events of the seeded schedule, each once its peers have done theirs
        before it (agent.replay): the in-process run, over a network."""
        net = self.transport
        if not isinstance(net, OnSchedule):
            raise ValueError("--sync async needs --period > 0, or a transport on the schedule")
        t = 0
        for t, step in net.events[self.id]:
            await net.wait_for_peers(t)
            over = False
            if step:
                over = await self.iterate(t)
            else:
                await self.gossip(t)
            await net.clock(t, over)
            if over:
                self.over = True
                break
        return min(max_iters, t // TICKS + 1)

    async def iterate(self, t: int) -> bool:
        """One step at tick ``t``."""
        self.patience.now = t
        try:
            return await super().iterate(t)
        finally:
            self.steps += 1

    async def gossip(self, t: int) -> None:
        """A push-sum exchange between two steps, on the last step's local value."""
        self.patience.now = t
        if self._local is not None and self.settings.consensus_rounds > 0:
            await self._exchange(t, self._local)

    async def neighbour_consensus(self, t: int, local: np.ndarray | None) -> np.ndarray | None:
        """The step's push-sum exchange, on its new local value; returns the estimate."""
        self._local = local
        if local is None or self.settings.consensus_rounds == 0:
            return local
        return await self._exchange(t, local)

    async def _exchange(self, t: int, local: np.ndarray) -> np.ndarray:
        """Take the neighbours' running sums, share the mass, send the sums."""
        bounds = self._gossip_bounds(local.size)
        n = self.transport.n_robots  # type: ignore[attr-defined]
        for m in self.patience.heard(CONSENSUS, set(range(n)) - {self.id}):
            try:
                running = unpack(m.body["values"], n=local.size + 1)
            except InvalidMessage:
                self.transport.stats.reject(m.sender, "invalid")
                continue
            delta = self.pushsum.take(m.sender, m.t, running)
            if delta is None or not delta.any():  # nothing new (a sum resent, not grown)
                continue
            if plausible_share(delta, running, bounds, n):
                self.pushsum.add(m.sender, t, delta)
            else:
                self.pushsum.refuse(m.sender)
                self.transport.stats.reject(m.sender, "implausible")
        estimate, sums = self.pushsum.step(local, self.neighbours, t)
        if bounds is not None:  # the locals' average is within them; a ratio of little
            estimate = np.clip(estimate, -bounds, bounds)  # weight may not be: see pushsum
        for j, running in sums.items():
            body = {"values": pack_array(running), "degree": len(self.neighbours)}
            await self.transport.publish(Message(CONSENSUS, self.id, t, to=j, body=body))
        return estimate.reshape(np.shape(local))


__all__ = ["AsyncBrain", "Heard"]
