"""The in-process swarm: N brains on one asyncio loop over a memory bus.

A run is a pure function of (scenario, policy, settings, seed): the brains
exchange only messages, the bus delivers them through the same codec and
validation as the network, and every collect returns its messages ordered by
sender, so neither task scheduling nor arrival order can change a bit.
BLAS is pinned to one thread so that the linear algebra is reproducible too.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

from threadpoolctl import threadpool_limits

from agent.brain import Brain
from agent.grid import Grid
from agent.policy import Policy
from agent.registry import make_policy
from agent.settings import Settings
from dias.metrics import RunLog
from fieldsim.scenario import Scenario
from fieldsim.service import FieldService
from swarm.loss import LossModel
from swarm.memory import MemoryBus
from swarm.messages import Message

DEFAULT_MAX_ITERS = 1000


def effective_scenario(scenario: Scenario, settings: Settings) -> Scenario:
    """The scenario with the settings' found radius d, when one is set."""
    if settings.found_radius is None:
        return scenario
    from dataclasses import replace

    return replace(scenario, found_radius=settings.found_radius)


async def run_swarm(
    scenario: Scenario,
    policy: str | Callable[[], Policy] = "dias",
    settings: Settings | None = None,
    seed: int = 0,
    max_iters: int = DEFAULT_MAX_ITERS,
    loss: LossModel | None = None,
    on_iteration: Callable[[int], None] | None = None,
) -> tuple[dict, RunLog]:
    """Run one trial in process; return its scored result (see dias.metrics) and the log."""
    settings = settings or Settings()
    scenario = effective_scenario(scenario, settings)
    factory = (lambda: make_policy(policy)) if isinstance(policy, str) else policy
    n = scenario.n_robots
    grid = Grid(scenario.map, settings.grid_size)
    log = RunLog(n, grid)
    service = FieldService(scenario, seed)
    bus_loss = loss or LossModel()
    bus = MemoryBus(n, field_handler=service.handle, loss=bus_loss, bounds=scenario.map)
    bus.observe(log)
    if on_iteration is not None:

        def progress(msg: Message) -> None:
            if msg.kind == "estimate" and msg.sender == 0:
                on_iteration(msg.t)

        bus.observe(progress)
    brains = [
        Brain(i, scenario.robot_starts[i], scenario.map, bus.endpoint(i), factory(), settings, seed)
        for i in range(n)
    ]
    started = time.perf_counter()
    await _run_all(brains, max_iters)
    result = {
        "schema": "dias.result/1",
        "policy": policy if isinstance(policy, str) else getattr(brains[0].policy, "name", "?"),
        "scenario": {"name": scenario.name, **scenario.to_dict()},
        "seed": seed,
        "max_iters": max_iters,
        "found_rule": settings.found_rule,
        "loss": {"p": bus_loss.p, "seed": bus_loss.seed, "kinds": sorted(bus_loss.kinds)},
        "settings": settings.to_dict(),
        **log.result(scenario, max_iters),
    }
    result["timing"]["wall_s"] = time.perf_counter() - started
    return result, log


async def _run_all(brains: list[Brain], max_iters: int) -> None:
    """Run every brain; on the first failure cancel the others and raise it alone."""
    tasks = [asyncio.create_task(b.run(max_iters)) for b in brains]
    done, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_EXCEPTION)
    for task in pending:
        task.cancel()
    await asyncio.gather(*pending, return_exceptions=True)
    for task in tasks:
        if task in done and task.exception() is not None:
            raise task.exception()


def simulate(scenario: Scenario, **kwargs) -> dict:
    """Synchronous :func:`run_swarm`, BLAS pinned to one thread; returns the result only."""
    return simulate_with_log(scenario, **kwargs)[0]


def simulate_with_log(scenario: Scenario, **kwargs) -> tuple[dict, RunLog]:
    """Synchronous :func:`run_swarm` with BLAS pinned to one thread."""
    with threadpool_limits(limits=1):
        return asyncio.run(run_swarm(scenario, **kwargs))
