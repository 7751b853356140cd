"""``dias-agent --id N``: one robot, one process, over a transport chosen by name.

The robot runs the same :class:`~agent.brain.Brain` as the in-process swarm;
only its transport differs: ``--transport NAME`` (default ``zenoh``) names a
backend of :mod:`swarm.transports`, which adds its own options to the command
line and opens the robot's :class:`~swarm.link.transport.Transport`.  The process
joins the swarm (``async with``), waits until every robot and the field are
alive, then runs in lockstep with a deadline on every phase, so a dead peer or
a dead field is noticed, never waited for forever.  It sees only the
scenario's map and its own start; the sources live with the field.  A robot
restarted mid-run with ``--rejoin`` joins the running swarm instead
(agent.rejoin).

Exit status: 0 when the run finished, 1 when it failed (the swarm or the
field did not show up, or the field stopped answering), 2 for bad input, 130
or 143 when interrupted by SIGINT or SIGTERM.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
import textwrap
import time

from threadpoolctl import threadpool_limits

from agent import bodies
from agent.async_brain import AsyncBrain, async_window, exchanges
from agent.brain import Brain
from agent.cli_args import (
    add_loss_arguments,
    add_run_arguments,
    make_loss,
    make_settings,
    setting_names,
)
from agent.estimate.grid import Grid
from agent.params import tunables
from agent.policies import make_policy
from agent.rejoin import rejoin
from agent.replay import OnSchedule, events_of
from agent.runinfo import RunInputs, finish_event, start_event
from agent.schedule import TICKS, Schedule, parse_slowed
from fieldsim.cli_args import OneLineParser, UsageError, add_scenario_arguments, load_scenario
from fieldsim.scenario import ScenarioError
from swarm import runfile, transports
from swarm.cliutil import RunFailed, add_config_argument, expand, number, option_value, run_tool
from swarm.link.transport import (
    FieldUnavailable,
    RobotSpec,
    SwarmIncomplete,
    SwarmRunning,
    TransportSetupError,
)

PROG = "dias-agent"


def transport_backend(name: str):
    """--transport: the backend module the name resolves to (swarm.transports.load)."""
    try:
        return transports.load(name)
    except transports.TransportNotFound as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def body_part(name: str):
    """--body: the body module the name resolves to (agent.bodies.load)."""
    try:
        return bodies.load(name)
    except bodies.BodyNotFound as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _add_part_arguments(p: argparse.ArgumentParser, typed: bool = False) -> None:
    p.add_argument(
        "--transport",
        default=transports.DEFAULT,
        metavar="NAME",
        help="how this robot reaches its peers and the field: a built-in "
        f"({', '.join(transports.builtin_names())}), an installed plug-in (entry-point group "
        f"{transports.ENTRY_POINT_GROUP}) or an importable module (e.g. a file on "
        f"PYTHONPATH); its options are listed below (default {transports.DEFAULT})",
        **({"type": transport_backend} if typed else {}),
    )
    p.add_argument(
        "--body",
        default=bodies.DEFAULT,
        metavar="NAME",
        help="the robot the brain drives: a built-in ({}), an installed plug-in "
        "(entry-point group {}) or an importable module; its options are listed below "
        "(default {}: the paper's simulated robot, sensing through dias-fieldsim)".format(
            ", ".join(bodies.builtin_names()), bodies.ENTRY_POINT_GROUP, bodies.DEFAULT
        ),
        **({"type": body_part} if typed else {}),
    )


def choose_parts(argv: list[str] | None):
    """Phase one of parsing: only --transport and --body, to know whose options to add."""
    pre = OneLineParser(prog=PROG, add_help=False)
    _add_part_arguments(pre, typed=True)
    known, _ = pre.parse_known_args(argv)
    return known.transport, known.body


def build_parser(backend=None, body=None) -> argparse.ArgumentParser:
    """The whole command line, with the options of the transport ``backend`` and of the
    ``body`` module (default: the default ones)."""
    backend = backend or transports.load(transports.DEFAULT)
    body = body or bodies.load(bodies.DEFAULT)
    p = OneLineParser(
        prog=PROG,
        description=textwrap.fill(
            "Run one robot of a DIAS swarm as its own process, over Zenoh by default "
            "(--transport). Start one dias-fieldsim and one dias-agent per robot id "
            "(0..N-1) with the same --run, scenario and seed; deploy/local.sh does all "
            "of it on one machine.",
            78,
        ),
        epilog=lambda: (
            "example: dias-agent --id 2 --run demo --set paper3 --trial 0 "
            "--listen tcp/127.0.0.1:7449 --connect tcp/127.0.0.1:7447\n\n" + setting_names()
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--id", type=int, required=True, metavar="N", help="this robot's id, 0..N-1")
    add_config_argument(p, "the run, scenario, algorithm, swarm and this robot's network options")
    _add_part_arguments(p)
    add_scenario_arguments(p)
    add_run_arguments(p)
    backend.add_arguments(p)
    body.add_arguments(p)
    g = add_loss_arguments(p)
    g.add_argument(
        "--start-timeout",
        type=number(0, above=True),
        default=30.0,
        metavar="SECONDS",
        help="how long to wait for every robot and the field to appear (default 30)",
    )
    g.add_argument(
        "--min-robots",
        type=int,
        metavar="K",
        help="after --start-timeout, go on with the robots there if at least K are (this one "
        "included), without the others; one that comes later joins the running swarm as a "
        "restarted robot does (default: wait for all, and fail without them)",
    )
    p.add_argument(
        "--period",
        type=number(0, 3600),
        default=0.0,
        metavar="SECONDS",
        help="the robot's control period: each iteration lasts at least this long, as on a "
        "robot whose controller runs at a fixed rate; it changes when things happen, never "
        "what is decided (default 0: as fast as the swarm can). With --sync async it is the "
        "robot's own rate on the wall clock; 0 replays the run's seeded schedule instead, "
        "as dias-sim --sync async does (agent/replay.py)",
    )
    p.add_argument(
        "--rejoin",
        action="store_true",
        help="this robot was restarted during a run (it died, or was killed): join the "
        "running swarm with the same --id and options, at where the field says it is, a "
        "few iterations on, instead of waiting for a whole swarm to start",
    )
    p.add_argument("--quiet", action="store_true", help="no log lines on stderr")
    p.add_argument(
        "--check",
        action="store_true",
        help="check every option (scenario, policy, settings, network) and exit, without "
        "joining: 0 if the robot would start, 2 with the reason (deploy/local.sh runs this "
        "first)",
    )
    return p


async def run_robot(args: argparse.Namespace, backend, body) -> int:
    scenario = load_scenario(args)
    n = scenario.n_robots
    if not 0 <= args.id < n:
        raise UsageError(f"--id {args.id} is out of range for a swarm of {n} robots (0-{n - 1})")
    settings, params = make_settings(args, None)  # None: a robot does not see the truth
    if settings.sync == "async" and args.rejoin:
        raise UsageError("--sync async takes no --rejoin")
    policy = make_policy(args.policy, None, params)
    loss = make_loss(args, n)
    if args.min_robots is not None and not 1 <= args.min_robots <= n:
        raise UsageError(f"--min-robots must be in 1..{n}, the swarm's size: got {args.min_robots}")
    spec = RobotSpec(args.id, n, scenario.map, loss, join_timeout=args.start_timeout)
    transport = backend.open_transport(args, spec)
    if args.check:
        return 0
    log = (
        (lambda *a: None)
        if args.quiet
        else (lambda m: print(f"{PROG} {args.id}: {m}", file=sys.stderr))
    )
    joined = time.monotonic()  # one --start-timeout for joining and waiting together
    try:
        async with transport:
            left = max(0.0, args.start_timeout - (time.monotonic() - joined))
            first, position = 0, scenario.robot_starts[args.id]
            missing: frozenset[int] = frozenset()
            try:
                late = args.rejoin
                if not late:
                    log(f"waiting for {n} robots and the field of {transport.label}")
                    try:
                        missing = await _wait_for_swarm(transport, left, args.min_robots)
                    except SwarmRunning:
                        log("the swarm has started without this robot: joining it")
                        late = True
                    if missing:
                        log(f"going on without robots {', '.join(map(str, sorted(missing)))}")
                if late:
                    log(f"rejoining {transport.label}")
                    first, position = await rejoin(transport, args.id, settings.timeout, left)
                    log(
                        f"rejoined after iteration {first}, at ({position[0]:g}, "
                        f"{position[1]:g}): its first iteration back is {first + 1}"
                    )
            except SwarmIncomplete as e:
                raise SwarmIncomplete(f"{e} (--start-timeout {args.start_timeout:g} s)") from None
            grid = Grid(scenario.map, settings.grid_size)
            robot = body.open_body(args, args.id, position, grid, transport, settings)
            net, schedule = transport, None
            if settings.sync == "async" and args.period <= 0:  # replay the seeded schedule
                slowed = parse_slowed(settings.slowed, n)
                schedule = Schedule.seeded(n, args.seed, slowed, settings.period_spread)
                events = events_of(schedule, args.max_iters * TICKS, exchanges(settings))
                net = OnSchedule(transport, events, max(settings.timeout, args.start_timeout))
            common = (
                args.id, position, scenario.map, net, policy, settings, args.seed,
                scenario.sensor_range(), robot,
            )  # fmt: skip
            if settings.sync == "lockstep":
                brain = Brain(*common)
            else:
                brain = AsyncBrain(*common, schedule=schedule)
                transport.inbox.window = transport.inbox.ahead = async_window(settings, schedule)
            inputs = RunInputs(
                policy=args.policy,
                settings=settings,
                max_iters=args.max_iters,
                n_robots=n,
                seed=args.seed,
                loss=loss,
                policy_params=tunables(policy),
            )
            try:
                iterations, wall = await _drive(brain, inputs, first, args.period, missing)
            finally:
                await asyncio.to_thread(robot.close)
            st = transport.stats
            steps = brain.steps if isinstance(brain, AsyncBrain) else iterations - first
            log(
                f"finished after {iterations} iterations in {wall:.1f} s: {steps} steps "
                f"({steps / wall:.2f} steps/s); dropped {st.invalid} invalid, "
                f"{st.forged} forged, {st.duplicates} duplicate, {st.out_of_window} out-of-window, "
                f"{st.oversized} oversized, {st.overflow} overflow and {st.implausible} "
                f"implausible messages and {st.unconfirmed} unconfirmed sources"
                + (f" (by sender: {st.by_sender})" if st.by_sender else "")
                + f"; {st.refused} measurements refused, {st.held} moves held; "
                f"sources known: {sorted(brain.known)}"
            )
            if hasattr(robot, "summary"):
                log(robot.summary())
        return 0
    except FieldUnavailable as e:
        raise RunFailed(str(e)) from None


async def _wait_for_swarm(transport, timeout: float, min_robots: int | None) -> frozenset[int]:
    """The robots the swarm goes on without (a transport that knows no ``min_robots`` is
    asked as before: it waits for all)."""
    if min_robots is None:
        await transport.wait_for_swarm(timeout)
        return frozenset()
    return await transport.wait_for_swarm(timeout, min_robots)


async def _drive(
    brain: Brain, inputs: RunInputs, first: int, period: float, missing: frozenset[int]
):
    """Run ``brain`` to the end between its start and finish events (the start names the
    robots it went on without); (iterations run to, wall seconds)."""
    transport = brain.transport
    await transport.publish(start_event(brain.id, inputs, missing))
    started = time.perf_counter()
    with threadpool_limits(limits=1):
        iterations = await brain.run(inputs.max_iters, first, period)
    await transport.publish(finish_event(brain.id, iterations, transport.stats))
    return iterations, time.perf_counter() - started


def _from_file(rf: runfile.RunFile, argv: list[str]) -> list[str]:
    """--config: robot --id's part of the run file."""
    text = option_value(argv, "--id")
    if text is None or not text.isdigit():
        raise runfile.RunFileError("with --config, --id N says which robot of the file this is")
    return rf.for_agent(int(text))


def main(argv: list[str] | None = None) -> int:
    try:
        argv = expand(sys.argv[1:] if argv is None else argv, _from_file)
    except runfile.RunFileError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    try:
        backend, chassis = choose_parts(argv)
    except SystemExit as e:  # an unknown --transport or --body (2)
        return e.code if isinstance(e.code, int) else 2

    def body(args: argparse.Namespace) -> int:
        async def guarded() -> int:
            task = asyncio.current_task()
            loop = asyncio.get_running_loop()
            caught: list[int] = []
            for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
                loop.add_signal_handler(sig, lambda c=code: (caught.append(c), task.cancel()))
            try:
                return await run_robot(args, backend, chassis)
            except asyncio.CancelledError:
                print(f"{PROG} {args.id}: interrupted", file=sys.stderr)
                return caught[0] if caught else 130

        return asyncio.run(guarded())

    return run_tool(
        PROG,
        build_parser(backend, chassis),
        argv,
        body,
        bad_input=(ScenarioError, TransportSetupError, ValueError),
        failures=(SwarmIncomplete,),
    )


if __name__ == "__main__":
    raise SystemExit(main())
