"""Shared by the field's tests: a valid scenario dict and a one-line request."""

from __future__ import annotations


def valid_scenario() -> dict:
    """A small valid scenario, as a file would hold it."""
    return {
        "map": [[0, 10], [0, 10]],
        "noise_std": 0.001,
        "found_radius": 0.4,
        "sources": [
            {"position": [2.0, 6.0], "variance": 0.8, "weight": 1.0},
            {"position": [8.0, 7.0], "variance": 0.9, "weight": 1.05},
        ],
        "robot_starts": [[1.0, 2.0], [2.0, 2.0], [3.0, 1.0]],
        "name": "demo",
    }


def ask(service, kind: str, robot: int, t: int, **body):
    """``service``'s answer to one request of ``kind`` from ``robot`` at iteration ``t``."""
    from swarm.wire.messages import Message

    return service.handle(Message(kind, robot, t, body=body))


def granted(service, kind: str, robot: int, t: int, **body) -> bool:
    """Whether ``service`` let ``robot`` sense (measure or detect) as asked: a refusal is
    answered with nothing sensed, and counted."""
    before = service.refused
    reply = ask(service, kind, robot, t, **body)
    assert reply is not None and reply.kind == f"{kind}_reply"  # every request is answered
    return service.refused == before
