"""In-process medium: N robot brains on one asyncio loop.

Delivery is synchronous inside ``publish`` (no queues, no tasks), so what a collect returns
depends only on which publishes happened before its deadline, never on scheduling. Every
message is encoded and decoded per receiver with swarm.wire.codec, so the simulation exercises the
same wire format, validation and receiver-side loss rule as the network transport.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Iterable

from swarm.link.endpoint import Endpoint
from swarm.link.loss import LossModel
from swarm.link.transport import SwarmIncomplete, missing_parts
from swarm.wire.codec import encode, pack_validated
from swarm.wire.geometry import Bounds
from swarm.wire.keys import topic
from swarm.wire.messages import FIELD, PEER_KINDS, REQUEST_KINDS, Message, validate

Observer = Callable[[Message], None]
FieldHandler = Callable[[Message], Message | None]
MEMORY_RUN = "memory"
"""The run name of the bus's keys: receivers check a message against its key on every
transport, so the bus files each message under the key Zenoh would carry it on."""


class MemoryBus:
    """Shared medium for robots ``0..n_robots-1``; endpoints exist from construction, so no
    message is missed by a brain that starts late.

    ``field_handler`` answers the field requests (None: no field server).
    ``bounds`` is passed to every receiver's validation (off-map positions are invalid).
    """

    def __init__(
        self,
        n_robots: int,
        field_handler: FieldHandler | None = None,
        loss: LossModel = LossModel(),  # noqa: B008 (frozen, immutable default)
        observers: Iterable[Observer] = (),
        *,
        bounds: Bounds | None = None,
        window: int = 2,
    ) -> None:
        if n_robots < 1:
            raise ValueError("n_robots must be >= 1")
        self.n_robots = n_robots
        self.field_handler = field_handler
        self.loss = loss
        self.bounds = bounds
        self._observers: list[Observer] = list(observers)
        self._dead: set[int] = set()
        self._left: dict[int, int] = {}  # robot -> the last iteration it ran
        self._alive = frozenset(range(n_robots))  # kept, not rebuilt: read many times a phase
        self._endpoints = [MemoryTransport(self, i, window) for i in range(n_robots)]

    def endpoint(self, robot_id: int) -> MemoryTransport:
        """The (unique) transport of ``robot_id``."""
        return self._endpoints[robot_id]

    def observe(self, callback: Observer) -> None:
        """Call ``callback`` with every published message, as normalised by validation and
        before loss (a recorder sees what was sent, not what arrived). Requests to the field
        server are not publishes and are not observed."""
        self._observers.append(callback)

    def kill(self, robot_id: int) -> None:
        """Mark a robot dead: its publishes are ignored and nobody waits for it any more
        (each peer counts it lost, as a Zenoh peer does when its token goes)."""
        self._dead.add(robot_id)
        for ep in self._endpoints:
            if ep.robot_id != robot_id:
                ep.lost(robot_id)
        self.leave(robot_id, -1)

    def revive(self, robot_id: int) -> MemoryTransport:
        """A killed robot started again: a fresh endpoint (nothing of its old inbox), alive
        and hearing everything from now on; its peers count it in once it joins."""
        self._dead.discard(robot_id)
        self._left.pop(robot_id, None)
        self._alive = self._alive | {robot_id}
        old = self._endpoints[robot_id]
        self._endpoints[robot_id] = MemoryTransport(self, robot_id, old.inbox.window)
        return self._endpoints[robot_id]

    def leave(self, robot_id: int, last_t: int) -> None:
        """A robot that is done after iteration ``last_t`` leaves: nobody waits for it any
        more, and it hears nothing of a later iteration (a Zenoh robot has closed its session
        by then).  What its peers send for ``last_t`` still reaches it, whoever finished
        first, so its counters do not depend on the order the robots finish in."""
        self._left[robot_id] = min(last_t, self._left.get(robot_id, last_t))
        self._alive = self._alive - {robot_id}
        for ep in self._endpoints:
            ep.inbox.wake()

    def alive(self) -> frozenset[int]:
        return self._alive

    def is_alive(self, robot_id: int) -> bool:
        return robot_id not in self._dead

    def _deliver(self, msg: Message, data: bytes) -> None:
        """To the robots that read it, as a Zenoh robot subscribes only to what it reads."""
        if msg.kind not in PEER_KINDS:
            return
        if msg.to is None:
            receivers: Iterable[int] = range(self.n_robots)
        elif 0 <= msg.to < self.n_robots:
            receivers = (msg.to,)
        else:
            receivers = ()
        key = topic(MEMORY_RUN, msg)
        checked = None  # once for all: every endpoint has the same run, map and team
        for dst in receivers:
            if dst == msg.sender or msg.t > self._left.get(dst, msg.t):
                continue
            endpoint = self._endpoints[dst]
            checked = checked or endpoint._check(key, data)
            endpoint._file(*checked)


class MemoryTransport(Endpoint):
    """One robot's endpoint on a :class:`MemoryBus`; implements swarm.link.transport.Transport."""

    label = "the memory bus"
    simulated_time = True

    def __init__(self, bus: MemoryBus, robot_id: int, window: int = 2) -> None:
        super().__init__(robot_id, bus.n_robots, bus.loss, bus.bounds, window, MEMORY_RUN)
        self.bus = bus

    async def publish(self, msg: Message) -> None:
        """Deliver ``msg`` now; an invalid outgoing message raises InvalidMessage (sender bug)."""
        self._check_publish(msg)
        if not self.bus.is_alive(self.robot_id):
            return
        m = validate(msg, n_robots=self.bus.n_robots)
        data = pack_validated(m)
        self.stats.published += 1
        for observer in self.bus._observers:
            observer(m)
        self.bus._deliver(m, data)

    async def request(self, msg: Message, timeout: float) -> Message | None:
        """Ask the field server synchronously (after one yield); None if there is none, the
        request is lost (only if its kind is made lossy) or the reply fails validation."""
        if msg.sender != self.robot_id:
            raise ValueError(f"robot {self.robot_id} cannot request as {msg.sender}")
        if msg.kind not in REQUEST_KINDS:
            raise ValueError(f"{msg.kind!r} is not a request kind")
        data = encode(msg, n_robots=self.bus.n_robots)
        await asyncio.sleep(0)
        handler = self.bus.field_handler
        reply = None
        if handler is not None and self.bus.is_alive(self.robot_id):
            if not self.bus.loss.keep(msg.sender, FIELD, msg.kind, msg.t, msg.r):
                self.stats.lost += 1
            elif (req := self._decode(data)) is not None:  # server-side validation
                reply = handler(req)
        if reply is None:
            self.stats.timeouts += 1
            return None
        return self._reply(msg, encode(reply, n_robots=self.bus.n_robots))

    def alive(self) -> frozenset[int]:
        return self.bus.alive()

    # -- lifecycle: every endpoint exists from the bus's construction ----------------------
    async def __aenter__(self) -> MemoryTransport:
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        return None

    async def wait_for_swarm(self, timeout: float, min_robots: int | None = None) -> frozenset[int]:
        """At once: nobody joins a memory bus later, so whoever is missing stays missing."""
        missing = set(range(self.n_robots)) - self.alive()
        if missing or self.bus.field_handler is None:
            raise SwarmIncomplete(
                f"robot {self.robot_id}: {missing_parts(missing, self.bus.field_handler is None)}"
                f" of {self.label} will never be there"
            )
        return frozenset()
