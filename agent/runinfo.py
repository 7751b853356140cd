"""What a robot tells observers about its run: the ``run`` start and finish messages.

A recording of a run must be enough to score it (``dias-report``), so each
robot announces the inputs it runs with and, at the end, what it did.  The
in-process runner writes the same messages, so both bodies record alike.
"""

from __future__ import annotations

from agent.settings import Settings
from swarm.loss import LossModel
from swarm.messages import Message, run_event
from swarm.transport import TransportStats


def loss_info(loss: LossModel) -> dict:
    return {"p": loss.p, "seed": loss.seed, "kinds": sorted(loss.kinds)}


def start_event(
    robot: int,
    *,
    policy: str,
    settings: Settings,
    max_iters: int,
    n_robots: int,
    seed: int,
    loss: LossModel,
) -> Message:
    return run_event(
        robot,
        "start",
        {
            "policy": policy,
            "settings": settings.to_dict(),
            "max_iters": max_iters,
            "n_robots": n_robots,
            "seed": seed,
            "loss": loss_info(loss),
        },
    )


def finish_event(robot: int, iterations: int, stats: TransportStats) -> Message:
    return run_event(
        robot, "finish", {"iterations": iterations, "stats": stats.as_dict()}, t=iterations
    )
