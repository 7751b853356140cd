"""The in-process swarm: N brains on one asyncio loop over a memory bus.

A run is a pure function of (scenario, policy, settings, seed): the brains
exchange only messages, the bus delivers them through the same codec and
validation as the network, and every collect returns its messages ordered by
sender, so neither task scheduling nor arrival order can change a bit.
BLAS is pinned to one thread so that the linear algebra is reproducible too.
"""

from __future__ import annotations

import asyncio
import re
import time
from collections.abc import Callable, Iterable, Mapping

from threadpoolctl import threadpool_limits

from agent.async_brain import AsyncBrain, async_window
from agent.body import Body
from agent.brain import Brain
from agent.estimate.grid import Grid
from agent.params import tunables
from agent.policies import make_policy
from agent.policy import Policy
from agent.rejoin import JOIN_LEAD, rejoin
from agent.runinfo import RunInputs, finish_event, start_event
from agent.schedule import TICKS, Schedule, parse_slowed, ticks_per_iteration
from agent.settings import DEFAULT_MAX_ITERS, Settings
from dias.mcaplog import LogClock, McapLog
from dias.metrics import RunLog
from dias.result import assemble_result
from fieldsim.scenario import Scenario
from fieldsim.service import MAX_LEAD, FieldService, scenario_event
from swarm.link.loss import LossModel
from swarm.link.memory import MemoryBus, MemoryTransport
from swarm.link.transport import SwarmIncomplete
from swarm.wire import keys
from swarm.wire.codec import encode
from swarm.wire.geometry import Point
from swarm.wire.messages import ESTIMATE, STATE, Message

BodyFactory = Callable[[int, Point, Grid, MemoryTransport, Settings], Body]
"""Builds robot ``id``'s body at ``start`` for the in-process swarm (see :func:`run_swarm`)."""


def effective_scenario(scenario: Scenario, settings: Settings) -> Scenario:
    """The scenario with the settings' found radius d, when one is set."""
    if settings.found_radius is None:
        return scenario
    return scenario.with_found_radius(settings.found_radius)


async def run_swarm(
    scenario: Scenario,
    policy: str | Callable[[], Policy] = "dias",
    settings: Settings | None = None,
    seed: int = 0,
    max_iters: int = DEFAULT_MAX_ITERS,
    loss: LossModel | None = None,
    on_iteration: Callable[[int], None] | None = None,
    recorder: Callable[[Message], None] | None = None,
    params: Iterable[tuple[str, str]] = (),
    kills: Mapping[int, int] | None = None,
    restarts: Mapping[int, int] | None = None,
    body: BodyFactory | None = None,
) -> tuple[dict, RunLog]:
    """Run one trial in process; return its scored result (see dias.metrics) and the log.

    ``policy`` is a registered name, built with the ``params`` overrides
    (``(name, raw value)`` pairs, as -p gives them), or a factory called once per robot.

    ``recorder`` sees every published message and, so that a recording alone can be scored,
    the same ``run`` events the Zenoh field and robots publish: the scenario
    (fieldsim.service.scenario_event), each robot's start before the run and its finish after
    it (agent.runinfo).

    ``kills`` maps a robot to the iteration before which it fails (it ran 0..T-1): it stops
    as a SIGKILLed process does, publishes no finish event, and the others search on.
    ``restarts`` maps a killed robot to the iteration at which it is started again; it
    rejoins the running swarm (agent.rejoin).

    ``body`` builds each robot's body (agent.body) from its id, start, grid, endpoint and
    settings; None: the paper's simulated robot (agent.bodies.sim).
    """
    settings = settings or Settings()
    scenario = effective_scenario(scenario, settings)
    params = list(params)
    if isinstance(policy, str):
        factory: Callable[[], Policy] = lambda: make_policy(policy, scenario, params)  # noqa: E731
    else:
        factory = policy
    n = scenario.n_robots
    grid = Grid(scenario.map, settings.grid_size)
    lockstep = settings.sync == "lockstep"
    if not lockstep and (kills or restarts):
        raise ValueError("kills and restarts are for lockstep runs (--sync lockstep)")
    schedule = Schedule.seeded(n, seed, parse_slowed(settings.slowed, n), settings.period_spread)
    ticks = ticks_per_iteration(settings.sync)
    log = RunLog(n, grid, scenario, by_position=settings.confirm == "measured", ticks=ticks)
    service = FieldService(scenario, seed, max_lead=MAX_LEAD * ticks)
    bus_loss = loss or LossModel()
    bus = MemoryBus(n, field_handler=service.handle, loss=bus_loss, bounds=scenario.map)
    service.present = bus.alive  # a robot that left or died holds nobody's sensing back
    bus.observe(log)
    if on_iteration is not None:

        def progress(msg: Message) -> None:
            if msg.kind == ESTIMATE and msg.sender == 0:
                on_iteration(msg.t // ticks)

        bus.observe(progress)
    sensing = scenario.sensor_range()

    def brain(robot: int, position: Point, endpoint: MemoryTransport) -> Brain:
        made = None if body is None else body(robot, position, grid, endpoint, settings)
        args = (robot, position, scenario.map, endpoint, factory(), settings, seed, sensing, made)
        if lockstep:
            return Brain(*args)
        endpoint.inbox.window = endpoint.inbox.ahead = async_window(settings, schedule)
        return AsyncBrain(*args, schedule=schedule)

    brains = [brain(i, scenario.robot_starts[i], bus.endpoint(i)) for i in range(n)]
    name = policy if isinstance(policy, str) else brains[0].policy.name
    inputs = RunInputs(
        policy=name,
        settings=settings,
        max_iters=max_iters,
        n_robots=n,
        seed=seed,
        loss=bus_loss,
        policy_params=tunables(brains[0].policy),
    )
    if recorder is not None:
        bus.observe(recorder)
        recorder(scenario_event(scenario, seed))
        for i in range(n):
            recorder(start_event(i, inputs))
    started = time.perf_counter()

    if lockstep:
        final = await _run_all(brains, max_iters, bus, kills or {}, restarts or {}, brain)
    else:
        final = await _run_async(brains, schedule, max_iters, bus)  # type: ignore[arg-type]
    for i in range(n):
        if not bus.is_alive(i):
            continue  # killed: a dead process reports nothing
        brain, iterations = final[i]
        finish = finish_event(i, iterations, brain.transport.stats)
        log(finish)
        if recorder is not None:
            recorder(finish)
    result = assemble_result(log, scenario, inputs)
    result["timing"]["wall_s"] = time.perf_counter() - started
    return result, log


async def _run_all(
    brains: list[Brain],
    max_iters: int,
    bus: MemoryBus,
    kills: Mapping[int, int],
    restarts: Mapping[int, int],
    rebuild: Callable[[int, Point, MemoryTransport], Brain],
) -> dict[int, tuple[Brain, int]]:
    """Run every brain; return each robot's last brain and its iteration count.  On the
    first failure cancel the others and raise it alone.  A brain done after iteration t
    leaves the bus (``leave(id, t)``), as a process closing its session leaves Zenoh; one of
    ``kills`` that reaches its iteration before the run is over dies there (``bus.kill``).
    One of ``restarts`` starts again once a state message of its iteration is published,
    with a fresh endpoint, and rejoins as ``dias-agent --rejoin`` does (agent.rejoin)."""
    final: dict[int, tuple[Brain, int]] = {}
    waiting = dict(restarts)
    settings = brains[0].settings

    async def run(brain: Brain, start: int = 0) -> None:
        stop = max_iters if start else min(kills.get(brain.id, max_iters), max_iters)
        iterations = await brain.run(stop, start)
        if brain.over or stop == max_iters:
            bus.leave(brain.id, iterations - 1)
        else:
            bus.kill(brain.id)
        final[brain.id] = (brain, iterations)

    async def restart(robot: int) -> None:
        endpoint = bus.revive(robot)
        try:
            first, position = await rejoin(
                endpoint, robot, settings.timeout, settings.timeout * JOIN_LEAD
            )
        except SwarmIncomplete:  # the run ended before it could join: it stays lost
            bus.kill(robot)
            return
        await run(rebuild(robot, position, endpoint), first)

    tasks = [asyncio.create_task(run(b)) for b in brains]

    def on_publish(msg: Message) -> None:
        for robot, t in list(waiting.items()):
            if msg.kind == STATE and msg.t >= t and not bus.is_alive(robot):
                del waiting[robot]
                tasks.append(asyncio.create_task(restart(robot)))

    bus.observe(on_publish)
    try:
        while live := [task for task in tasks if not task.done()]:
            done, _ = await asyncio.wait(live, return_when=asyncio.FIRST_EXCEPTION)
            for task in done:
                if task.exception() is not None:
                    raise task.exception()
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
    return final


async def _run_async(
    brains: list[AsyncBrain], schedule: Schedule, max_iters: int, bus: MemoryBus
) -> dict[int, tuple[Brain, int]]:
    """Step the robots of an asynchronous run in the order of their ticks (agent.schedule);
    return each robot's brain and its step count.  A robot done leaves the bus."""
    final: dict[int, tuple[Brain, int]] = {}
    for t, i, step in schedule.events(max_iters * TICKS, brains[0].exchanges):
        if i in final:
            continue
        if not step:
            await brains[i].gossip(t)
        elif await brains[i].iterate(t):
            brains[i].over = True
            bus.leave(i, t)
            final[i] = (brains[i], brains[i].steps)
        if len(final) == len(brains):
            break
    return {b.id: final.get(b.id, (b, b.steps)) for b in brains}


def run_name(scenario: Scenario, seed: int) -> str:
    """The run name of an in-process recording: the scenario and seed, as one key chunk."""
    name = re.sub(r"[^A-Za-z0-9_.-]", "-", f"{scenario.name}-s{seed}")[-64:]
    return name if name[0].isalnum() else "r" + name[-63:]


def mcap_recorder(log: McapLog, run: str, clock: LogClock) -> Callable[[Message], None]:
    """An observer that writes each message to ``log`` as the Zenoh recorder would: under
    its Zenoh key, msgpack encoded, stamped with the time it was seen."""
    return lambda msg: log.write(keys.topic(run, msg), encode(msg), clock())


def simulate(scenario: Scenario, **kwargs) -> dict:
    """Synchronous :func:`run_swarm`, BLAS pinned to one thread; returns the result only."""
    return simulate_with_log(scenario, **kwargs)[0]


def simulate_with_log(scenario: Scenario, **kwargs) -> tuple[dict, RunLog]:
    """Synchronous :func:`run_swarm` with BLAS pinned to one thread."""
    with threadpool_limits(limits=1):
        return asyncio.run(run_swarm(scenario, **kwargs))
