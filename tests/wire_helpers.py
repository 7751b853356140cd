"""Messages the wire-layer tests build: a small map and a well-formed state message."""

from __future__ import annotations

from swarm.wire.messages import Message

BOUNDS = ((0.0, 10.0), (0.0, 5.0))


def state(sender: int, t: int = 0, x: float = 1.0, to: int | None = None) -> Message:
    body = {"position": [x, 2.0], "velocity": (0, -0.5), "mode": "sensing"}
    return Message("state", sender, t, to=to, body=body)
