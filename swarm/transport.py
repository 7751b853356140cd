"""The interface every transport (memory bus, Zenoh) offers to a robot brain.

Kept minimal and asyncio-native so the brain is transport agnostic: the lockstep loop only
publishes, collects a kind for (t, r), and queries the field server.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import Protocol

from swarm.messages import Message


@dataclass(slots=True)
class TransportStats:
    """Per-endpoint counters; the receiver counts what it sees, so they sum over a swarm."""

    published: int = 0  # messages this endpoint sent
    delivered: int = 0  # messages accepted into this endpoint's inbox
    lost: int = 0  # dropped by the loss model (tombstoned)
    invalid: int = 0  # failed decode/validation (or rejected payload, e.g. wrong length)
    duplicates: int = 0  # a second message for the same (kind, t, r, sender)
    stale: int = 0  # too old, or arrived after its (kind, t, r) was collected without it
    timeouts: int = 0  # collects/requests that hit their deadline

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class Transport(Protocol):
    """What a brain needs from the network; see swarm.memory for the reference semantics."""

    robot_id: int
    stats: TransportStats

    async def publish(self, msg: Message) -> None:
        """Send ``msg`` (broadcast if ``msg.to is None``); never delivered to the sender."""
        ...

    async def collect(
        self, kind: str, t: int, r: int, peers: Iterable[int], timeout: float
    ) -> dict[int, Message]:
        """Messages of ``kind`` for (t, r) from ``peers``, addressed to us or broadcast.

        Returns once every peer is heard, known lost or dead, or after ``timeout`` seconds;
        ordered by sender id so callers iterate deterministically.
        """
        ...

    async def request(self, msg: Message, timeout: float) -> Message | None:
        """Query the field server (measure/detect/status); None on timeout or no server."""
        ...

    def alive(self) -> frozenset[int]:
        """Robot ids currently believed alive, including our own."""
        ...
