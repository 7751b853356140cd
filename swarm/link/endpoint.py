"""What every transport does on receipt, written once.

A received payload is checked against its kind's size cap, decoded and
validated, and believed only if the key it came on names the same sender, kind
and recipient as the payload (on Zenoh, the access rules let only robot i
publish under robot i's keys, so the key is the authenticated sender).  Then
the receiver-side loss rule decides whether it reaches the inbox or leaves a
tombstone there.  The memory
bus and the Zenoh transport both deliver bytes here, so a message means the
same thing, is dropped for the same reasons and is lost by the same rule in
both bodies.

A ``join`` message is control, like a liveliness token: it is never lost by the rule
and only records from which iteration its sender takes part again (:meth:`members`).
"""

from __future__ import annotations

from collections.abc import Iterable

from swarm.link.inbox import Inbox
from swarm.link.loss import LossModel
from swarm.link.transport import TransportStats
from swarm.wire.codec import decode
from swarm.wire.geometry import Bounds
from swarm.wire.keys import check_run_name, check_topic, kind_of, sender_of
from swarm.wire.messages import JOIN, REPLY_OF, REQUEST_KINDS, SIZE_CAPS, InvalidMessage, Message

NEVER = 2**63
"""The iteration from which a lost robot that has not announced a join takes part."""


class Endpoint:
    """Receive side of one robot's transport: decode, validate, lose, file.

    ``simulated_time``: the brains share one event loop (the memory bus), so how long one
    waits for another is how long the others took to compute, a matter of the machine,
    not of the run; there nobody is late (a collect's ``patience`` costs are 0), and a run
    stays a pure function of its inputs."""

    simulated_time = False

    def __init__(
        self,
        robot_id: int,
        n_robots: int,
        loss: LossModel,
        bounds: Bounds | None,
        window: int = 2,
        run: str = "memory",
    ) -> None:
        self.run = check_run_name(run)
        self.robot_id = robot_id
        self.n_robots = n_robots
        self.loss = loss
        self.bounds = bounds
        self.stats = TransportStats()
        self.inbox = Inbox(owner=robot_id, stats=self.stats, window=window)
        self._joins: dict[int, int] = {}  # robot -> first iteration it takes part in again
        self.running = False  # the swarm has formed (or we rejoined it): a robot gone is lost

    def _decode(self, data: bytes, sender: int | None = None) -> Message | None:
        try:
            return decode(data, bounds=self.bounds, n_robots=self.n_robots)
        except InvalidMessage:
            self.stats.reject(sender, "invalid")
            return None

    def _reply(self, request: Message, data: bytes) -> Message | None:
        """The field's answer to ``request`` from its bytes; None, counted invalid, unless it
        decodes to the reply kind of the request, addressed to us (or to everyone)."""
        reply = self._decode(data)
        if reply is None:
            return None
        if reply.kind != REPLY_OF[request.kind] or reply.to not in (None, self.robot_id):
            self.stats.invalid += 1
            return None
        return reply

    def _check_publish(self, msg: Message) -> None:
        """A robot publishes only as itself, and never a request (sender bugs: ValueError)."""
        if msg.sender != self.robot_id:
            raise ValueError(f"robot {self.robot_id} cannot publish as {msg.sender}")
        if msg.kind in REQUEST_KINDS:
            raise ValueError("requests go through request(), not publish()")

    def _receive(self, key: str, data: bytes) -> None:
        """File a payload that came on ``key``: dropped and counted if it is over its kind's
        cap, invalid, or not what its key says (forged)."""
        self._file(*self._check(key, data))

    def _check(self, key: str, data: bytes) -> tuple[int | None, Message | str]:
        """What a payload on ``key`` is: its sender by the key, and the message, or why it
        is refused.  It depends only on the run, the map and the team, so the memory bus
        checks each broadcast once for all its receivers (n robots each decoding each of
        the others' broadcasts was a cost of the simulation that grew as n squared)."""
        sender = sender_of(self.run, key, self.n_robots)
        if len(data) > SIZE_CAPS.get(kind_of(self.run, key), 0):
            return sender, "oversized"
        try:
            msg = decode(data, bounds=self.bounds, n_robots=self.n_robots)
        except InvalidMessage:
            return sender, "invalid"
        return sender, msg if check_topic(self.run, key, msg) else "forged"

    def _file(self, sender: int | None, checked: Message | str) -> None:
        """Count a refused message against its sender, or file it for this robot."""
        if isinstance(checked, str):
            self.stats.reject(sender, checked)
            return
        msg = checked
        if msg.sender == self.robot_id:  # a robot never hears itself: a message in its
            self.stats.reject(sender, "forged")  # name is someone else's
            return
        if msg.kind == JOIN:
            self._joins[msg.sender] = msg.t
            return
        if self.inbox.is_ahead(msg.t):  # before the loss rule, which may follow a chain to t
            self.stats.reject(sender, "out_of_window")
            return
        if self.loss.keep(msg.sender, self.robot_id, msg.kind, msg.t, msg.r):
            self.inbox.put(msg)
        else:
            self.inbox.mark_lost(msg.kind, msg.t, msg.r, msg.sender)

    def alive(self) -> frozenset[int]:  # pragma: no cover - overridden
        raise NotImplementedError

    def members(self, t: int) -> frozenset[int]:
        """The live robots that take part in iteration ``t``: every live one, except that a
        robot once lost (:meth:`lost`) takes part again only from the iteration its ``join``
        message names, so that no robot waits for a restarted peer before it is in step."""
        if not self._joins:  # nobody was ever lost: every live robot (read several times a phase)
            return self.alive()
        return frozenset(j for j in self.alive() if self._joins.get(j, 0) <= t)

    def lost(self, robot: int) -> None:
        """``robot`` left the running swarm: it is no member until it announces a join."""
        self._joins[robot] = NEVER

    def resume_at(self, t: int) -> None:
        """This robot takes part from iteration ``t`` of a running swarm (a rejoin): its
        inbox takes the messages of iterations t - 1 and t from now on."""
        self.inbox.resume_at(t)
        self.running = True

    async def collect(
        self,
        kind: str,
        t: int,
        r: int,
        peers: Iterable[int],
        timeout: float,
        patience: dict[int, float] | None = None,
    ) -> dict[int, Message]:
        if not self.simulated_time:
            return await self.inbox.gather(kind, t, r, peers, timeout, self.alive, patience)
        got = await self.inbox.gather(kind, t, r, peers, timeout, self.alive)
        if patience is not None:  # nobody is late in simulated time
            patience.update(dict.fromkeys(patience, 0.0))
        return got
