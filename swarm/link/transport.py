"""The interface every transport (memory bus, Zenoh, a plug-in) offers to a robot.

Kept minimal and asyncio-native so the brain is transport agnostic: the lockstep loop only
publishes, collects a kind for (t, r), and queries the field server.  Around the loop, a
process joins and leaves with ``async with transport:`` and waits for the whole swarm with
:meth:`Transport.wait_for_swarm`; the errors of those steps are the classes below, so that a
process maps them onto exit statuses without knowing which transport it runs on.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from typing import Protocol

from swarm.link.loss import LossModel
from swarm.wire.geometry import Bounds
from swarm.wire.messages import Message


@dataclass(slots=True)
class TransportStats:
    """Per-endpoint counters; the receiver counts what it sees, so they sum over a swarm."""

    published: int = 0  # messages this endpoint sent
    delivered: int = 0  # messages accepted into this endpoint's inbox
    lost: int = 0  # waited for, and dropped by the loss model (tombstoned)
    invalid: int = 0  # failed decode/validation (or rejected payload, e.g. wrong length)
    forged: int = 0  # well formed, but the key does not name its sender, kind or recipient
    oversized: int = 0  # larger than its kind's cap (swarm.wire.messages.SIZE_CAPS), not read
    overflow: int = 0  # arrived while too much was already waiting to be read, not read
    duplicates: int = 0  # a second message for the same (kind, t, r, sender)
    stale: int = 0  # too old, or arrived after its (kind, t, r) was collected without it
    out_of_window: int = 0  # too far ahead of the latest collected iteration
    timeouts: int = 0  # collects/requests that hit their deadline
    refused: int = 0  # own measurements the field refused (out of reach, or ahead of the swarm)
    unconfirmed: int = 0  # sources a peer declared that the field did not back
    implausible: int = 0  # peer data beyond what the world allows: values, counts (dropped)
    held: int = 0  # iterations whose control was not finite: the robot held its position
    late: int = 0  # iterations in which a peer used up its waiting budget (agent.patience)
    given_up: int = 0  # peers treated as lost for being late iteration after iteration
    by_sender: dict[int, int] = field(default_factory=dict)  # messages dropped, per sender

    def reject(self, sender: int | None, reason: str) -> None:
        """Count one dropped message under ``reason`` (a counter's name) and, if it is
        known, its sender."""
        setattr(self, reason, getattr(self, reason) + 1)
        if sender is not None:
            self.by_sender[sender] = self.by_sender.get(sender, 0) + 1

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class RobotSpec:
    """What a transport is opened for: robot ``robot_id`` of a team of ``n_robots`` on the
    map ``bounds``, with the receiver-side ``loss`` model; ``join_timeout`` bounds how long
    joining may wait to be connected (a networked transport checks the id once it is)."""

    robot_id: int
    n_robots: int
    bounds: Bounds
    loss: LossModel = field(default_factory=LossModel)
    join_timeout: float = 30.0


class TransportSetupError(RuntimeError):
    """The transport's configuration is invalid or it cannot be opened (bad input)."""


class RobotIdTaken(TransportSetupError):
    """Another live process already holds this robot id (bad input)."""


class FieldUnavailable(RuntimeError):
    """The field (the world a simulated robot senses) is gone, or did not answer a robot
    that cannot start without it."""


class SwarmIncomplete(RuntimeError):
    """:meth:`Transport.wait_for_swarm` gave up; the message names who is missing."""


class SwarmRunning(RuntimeError):
    """:meth:`Transport.wait_for_swarm`: the swarm has already started without this robot
    (it came after ``min_robots`` went on without it): it joins as a restarted robot does
    (agent.rejoin)."""


def missing_parts(missing_robots: Iterable[int], field_missing: bool) -> str:
    """Who is missing, in words: ``"robots 1, 2 and the field"``."""
    ids = sorted(missing_robots)
    parts = [f"robot{'s' if len(ids) > 1 else ''} {', '.join(map(str, ids))}"] if ids else []
    parts += ["the field"] if field_missing else []
    return " and ".join(parts)


class Transport(Protocol):
    """What a robot needs from the network; see swarm.link.memory for the reference semantics.

    Lifecycle: ``async with transport:`` joins (declares everything and claims the robot
    id, raising :class:`RobotIdTaken` if a live process holds it) and leaves (undeclares);
    inside it, ``await transport.wait_for_swarm(timeout)`` returns once every robot
    ``0..n_robots-1`` and the field are alive.  Then the brain iterates with publish,
    collect, request and alive.
    """

    robot_id: int
    n_robots: int
    stats: TransportStats
    label: str  # the swarm it joins, for messages to people (Zenoh: "run 'demo'")

    async def __aenter__(self) -> Transport:
        """Join the swarm: declare everything, claim ``robot_id``; returns the transport."""
        ...

    async def __aexit__(self, *exc_info: object) -> None:
        """Leave: undeclare everything (after letting the last messages leave on success)."""
        ...

    async def wait_for_swarm(self, timeout: float, min_robots: int | None = None) -> frozenset[int]:
        """Until every robot and the field are alive; returns the robots it goes on without.

        After ``timeout`` seconds: with at least ``min_robots`` robots (ourselves included)
        and the field there, go on without the others (they are :meth:`lost` until they
        join), else :class:`SwarmIncomplete`, its one-line message naming who is missing.
        :class:`SwarmRunning` if the swarm already went on without us."""
        ...

    async def publish(self, msg: Message) -> None:
        """Send ``msg`` (broadcast if ``msg.to is None``); never delivered to the sender."""
        ...

    async def collect(
        self,
        kind: str,
        t: int,
        r: int,
        peers: Iterable[int],
        timeout: float,
        patience: dict[int, float] | None = None,
    ) -> dict[int, Message]:
        """Messages of ``kind`` for (t, r) from ``peers``, addressed to us or broadcast.

        Returns once every peer is heard, known lost or dead, or after ``timeout`` seconds;
        ordered by sender id so callers iterate deterministically.  ``patience`` (see
        :meth:`swarm.link.inbox.Inbox.gather`): in, the most seconds to wait for each peer;
        out, what each cost.
        """
        ...

    async def request(self, msg: Message, timeout: float) -> Message | None:
        """Query the field server (measure/detect/status/confirm/locate); None on timeout or
        no server, :class:`FieldUnavailable` if a networked field is gone for good."""
        ...

    def alive(self) -> frozenset[int]:
        """Robot ids currently believed alive, including our own."""
        ...

    def members(self, t: int) -> frozenset[int]:
        """The live robots taking part in iteration ``t`` (swarm.link.endpoint: a robot once lost
        only from the iteration of its ``join``)."""
        ...

    def resume_at(self, t: int) -> None:
        """Take part from iteration ``t`` of a running swarm (a restarted robot's rejoin)."""
        ...

    def lost(self, robot: int) -> None:
        """Count ``robot`` out of the running swarm until it announces a ``join``."""
        ...
