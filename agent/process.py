"""``dias-agent --id N``: one robot, one process, over Zenoh.

The robot runs the same :class:`~agent.brain.Brain` as the in-process swarm;
only its transport differs.  It knows its peers from liveliness tokens, not
from a list: it starts iterating once every robot of the swarm and the field
are alive, then runs in lockstep with a deadline on every phase, so a dead
peer or a dead field is noticed, never waited for forever.  It sees only the
scenario's map and its own start; the sources live in ``dias-fieldsim``.

Exit status: 0 when the run finished, 1 when it failed (the swarm or the
field did not show up, or the field stopped answering), 2 for bad input, 130
or 143 when interrupted by SIGINT or SIGTERM.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
import textwrap
import time
from collections.abc import Callable

from threadpoolctl import threadpool_limits

from agent.brain import Brain, FieldUnavailable
from agent.cli_args import (
    SETTING_NAMES,
    add_loss_arguments,
    add_run_arguments,
    make_loss,
    make_settings,
)
from agent.policies import make_policy
from agent.runinfo import finish_event, start_event
from fieldsim.cli_args import OneLineParser, UsageError, add_scenario_arguments, load_scenario
from fieldsim.scenario import ScenarioError
from swarm import keys
from swarm.cliutil import run_tool
from swarm.zenoh_transport import ZenohTransport
from swarm.zsession import (
    ZenohSetupError,
    add_zenoh_arguments,
    close_session,
    config_from_args,
    open_session,
)

PROG = "dias-agent"


class RunFailed(RuntimeError):
    """The run could not go on; the message is the one line printed."""


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description=textwrap.fill(
            "Run one robot of a DIAS swarm as its own process over Zenoh. Start one "
            "dias-fieldsim and one dias-agent per robot id (0..N-1) with the same --run, "
            "scenario and seed; deploy/local.sh does all of it on one machine.",
            78,
        ),
        epilog="example: dias-agent --id 2 --run demo --set paper3 --trial 0 "
        "--listen tcp/127.0.0.1:7449 --connect tcp/127.0.0.1:7447\n\n" + SETTING_NAMES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--id", type=int, required=True, metavar="N", help="this robot's id, 0..N-1")
    add_scenario_arguments(p)
    add_run_arguments(p)
    add_zenoh_arguments(p)
    g = add_loss_arguments(p)
    g.add_argument(
        "--start-timeout",
        type=float,
        default=30.0,
        metavar="SECONDS",
        help="how long to wait for every robot and the field to appear (default 30)",
    )
    p.add_argument("--quiet", action="store_true", help="no log lines on stderr")
    return p


async def wait_for(
    transport: ZenohTransport, condition: Callable[[], bool], timeout: float
) -> bool:
    """Until ``condition()`` holds, re-checked at every liveliness change; False on timeout."""
    deadline = time.monotonic() + timeout
    while not condition():
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        with contextlib.suppress(asyncio.TimeoutError):
            await asyncio.wait_for(transport.membership.wait(), left)
    return True


def id_in_use(session, run: str, robot: int) -> bool:
    """Whether a live process already holds robot ``robot``'s token (a blocking query)."""
    replies = session.liveliness().get(keys.alive(run, robot), timeout=1.0)
    return any(r.ok is not None for r in replies)


async def wait_for_swarm(transport: ZenohTransport, timeout: float) -> None:
    """Until every robot 0..N-1 and the field hold liveliness tokens, or fail after timeout."""
    want = frozenset(range(transport.n_robots))
    if await wait_for(
        transport, lambda: transport.alive() == want and transport.field_alive, timeout
    ):
        return
    missing = sorted(want - transport.alive())
    parts = (
        [f"robot{'s' if len(missing) > 1 else ''} {', '.join(map(str, missing))}"]
        if missing
        else []
    )
    parts += [] if transport.field_alive else ["the field"]
    raise RunFailed(
        f"robot {transport.robot_id}: gave up after {timeout:g} s waiting for "
        f"{' and '.join(parts)} of run {transport.run!r} (are they started, with the "
        f"same --run, and is a --connect endpoint reachable?)"
    )


async def run_robot(args: argparse.Namespace) -> int:
    scenario = load_scenario(args)
    n = scenario.n_robots
    if not 0 <= args.id < n:
        raise UsageError(f"--id {args.id} is out of range for a swarm of {n} robots (0-{n - 1})")
    settings = make_settings(args)
    policy = make_policy(args.policy)
    keys.check_run_name(args.run)
    loss = make_loss(args)
    config = config_from_args(args)
    log = (
        (lambda *a: None)
        if args.quiet
        else (lambda m: print(f"{PROG} {args.id}: {m}", file=sys.stderr))
    )

    session = await asyncio.to_thread(open_session, config)
    transport = ZenohTransport(session, args.run, args.id, n, loss=loss, bounds=scenario.map)
    try:
        transport.start()
        # A robot already holding our id shows in the liveliness history; once the field
        # is seen we are connected, and a liveliness query then reaches every live peer.
        await wait_for(
            transport, lambda: transport.field_alive or transport.id_taken, args.start_timeout
        )
        if transport.id_taken or await asyncio.to_thread(id_in_use, session, args.run, args.id):
            raise UsageError(f"robot id {args.id} is already running in run {args.run!r}")
        transport.announce()
        log(f"waiting for {n} robots and the field of run {args.run!r}")
        await wait_for_swarm(transport, args.start_timeout)
        await asyncio.sleep(0.2)  # let the peers' subscriptions settle everywhere
        brain = Brain(
            args.id,
            scenario.robot_starts[args.id],
            scenario.map,
            transport,
            policy,
            settings,
            args.seed,
        )
        await transport.publish(
            start_event(
                args.id,
                policy=args.policy,
                settings=settings,
                max_iters=args.max_iters,
                n_robots=n,
                seed=args.seed,
                loss=loss,
            )
        )
        started = time.perf_counter()
        with threadpool_limits(limits=1):
            iterations = await brain.run(args.max_iters)
        await transport.publish(finish_event(args.id, iterations, transport.stats))
        wall = time.perf_counter() - started
        log(
            f"finished after {iterations} iterations in {wall:.1f} s "
            f"({iterations / wall:.1f} it/s); sources known: {sorted(brain.known)}"
        )
        await asyncio.sleep(0.2)  # let the last puts leave before the session closes
        return 0
    except FieldUnavailable as e:
        raise RunFailed(str(e)) from None
    finally:
        transport.stop()
        await close_session(session)


def main(argv: list[str] | None = None) -> int:
    def body(args: argparse.Namespace) -> int:
        async def guarded() -> int:
            task = asyncio.current_task()
            loop = asyncio.get_running_loop()
            caught: list[int] = []
            for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
                loop.add_signal_handler(sig, lambda c=code: (caught.append(c), task.cancel()))
            try:
                return await run_robot(args)
            except asyncio.CancelledError:
                print(f"{PROG} {args.id}: interrupted", file=sys.stderr)
                return caught[0] if caught else 130

        return asyncio.run(guarded())

    return run_tool(
        PROG,
        build_parser(),
        argv,
        body,
        bad_input=(ScenarioError, ZenohSetupError, ValueError),
        failures=(RunFailed,),
    )


if __name__ == "__main__":
    raise SystemExit(main())
