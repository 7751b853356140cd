"""Command-line pieces for the robots' algorithm, shared by dias-sim and dias-agent.

``-p NAME=VALUE`` reaches two kinds of names: the robot settings every policy
shares (``agent.settings.Settings``, ``gp.*``), and the chosen policy's own
constructor parameters (``beta``, ``mpc.horizon``, ``seeker.radius``...).
Both are checked when the command line is parsed, before any work starts.
"""

from __future__ import annotations

import argparse
import textwrap
from functools import cache

from agent.params import described, split_assignment
from agent.policies import BUILTIN, POLICIES, make_policy, resolve
from agent.policy import PolicyError
from agent.presets import PRESETS, preset_assignments
from agent.schedule import parse_slowed
from agent.settings import DEFAULT_MAX_ITERS, FOUND_RULES, STOPS, SYNCS, Settings
from fieldsim.cli_args import UsageError
from fieldsim.paper import paper_trial
from fieldsim.scenario import Scenario
from swarm.link.loss import LossModel
from swarm.wire.messages import MAX_ITERATIONS

Assignments = list[tuple[str, str]]


def _wrap(text: str) -> str:
    return textwrap.fill(text, 78, break_on_hyphens=False, subsequent_indent="  ")


def _rows(items: list[tuple[str, object, str]]) -> list[str]:
    """``  name=default  meaning`` lines, the meanings in one column."""
    cells = [
        (f"{name}={'' if value is None else _plain(value)}", why) for name, value, why in items
    ]
    width = max(len(c) for c, _ in cells) + 2
    return [f"  {c:<{width}}{why}" for c, why in cells]


def _plain(value: object) -> str:
    if value is None:
        return "none"
    return ",".join(f"{v:g}" for v in value) if isinstance(value, tuple) else str(value)


@cache
def setting_names() -> str:
    """The --param names for the commands' --help, each with its default and meaning: the
    robot settings, then each policy's (a variant of DIAS lists only what differs)."""
    example = paper_trial("paper3", 0)  # the oracle's factory needs some scenario
    lines = ["robot settings for -p NAME=VALUE (any policy), with their defaults:"]
    lines += _rows(Settings().described())
    dias = {(n, v) for n, v, _ in described(make_policy("dias", example))}
    for name in BUILTIN:
        items = described(make_policy(name, example))
        if name != "dias" and name.startswith("dias"):
            items = [x for x in items if (x[0], x[1]) not in dias]
            lines.append(f"{name} parameters: dias's, and")
        else:
            lines.append(f"{name} parameters:")
        lines += _rows(items)
    return "\n".join(lines)


def policy_name(text: str) -> str:
    """--policy: a registered name or MODULE:FACTORY that resolves, checked when parsed."""
    try:
        resolve(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """--policy, --max-iters, -p/--param, --preset, --found-rule, --stop and --sync."""
    run = p.add_argument_group("algorithm")
    run.add_argument(
        "--policy",
        default="dias",
        type=policy_name,
        metavar="NAME",
        help=f"the robots' algorithm: {', '.join(sorted(POLICIES))} (default dias), or "
        "MODULE:FACTORY, a factory in an importable module (docs/plugins.md)",
    )
    run.add_argument(
        "--max-iters",
        type=int,
        default=DEFAULT_MAX_ITERS,
        metavar="N",
        help=f"stop after N iterations if not all sources are found "
        f"(default {DEFAULT_MAX_ITERS}, the authors' cap)",
    )
    run.add_argument(
        "-p",
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="change one setting of the robots or of the policy, e.g. -p beta=3, "
        "-p mpc.horizon=20 or -p gp.max_iter=10 (repeat for several; names listed below)",
    )
    run.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        help="a named bundle of -p settings, applied before your own -p: 'authors' runs "
        "DIAS as its authors did for the paper's figures (docs/algorithm.md)",
    )
    run.add_argument(
        "--found-rule",
        choices=FOUND_RULES,
        help="when a robot may declare a source: 'authors' (only while seeking it, "
        "the default) or 'paper' (any sample near it); same as -p found_rule=...",
    )
    run.add_argument(
        "--stop",
        choices=STOPS,
        help="when the run ends: 'supervisor' (the field says every source is found; the "
        "default, as in the paper's experiments) or 'self' (the robots agree that nothing "
        "is left; docs/algorithm.md); same as -p stop=...",
    )
    run.add_argument(
        "--sync",
        choices=SYNCS,
        help="'lockstep' (every robot waits for its peers each iteration; the default, as in "
        "the paper) or 'async' (each robot at its own rate on its peers' latest data, push-sum "
        "gossip; dias-agent needs --period; docs/algorithm.md); same as -p sync=...",
    )


def split_params(items: list[str]) -> tuple[Assignments, Assignments]:
    """``name=value`` strings -> (robot settings, policy parameters), by name."""
    robot: Assignments = []
    policy: Assignments = []
    for item in items:
        try:
            name, raw = split_assignment(item)
        except ValueError as e:
            raise UsageError(f"--param: {e}") from None
        (robot if name in Settings.names() else policy).append((name, raw))
    return robot, policy


def make_settings(
    args: argparse.Namespace, scenario: Scenario | None
) -> tuple[Settings, Assignments]:
    """The robot settings and the policy's parameter overrides from -p, --found-rule,
    --stop and --sync (a shortcut wins over the same -p), both checked now: the policy is built once
    (with ``scenario``, which is None where the robots must not see the truth)."""
    if not 1 <= args.max_iters <= MAX_ITERATIONS:
        raise UsageError(f"--max-iters must be in [1, {MAX_ITERATIONS}], got {args.max_iters}")
    robot, policy = split_params(preset_assignments(args.preset) + list(args.param))
    if args.found_rule is not None:
        robot.append(("found_rule", args.found_rule))
    for name in ("stop", "sync"):
        if getattr(args, name) is not None:
            robot.append((name, getattr(args, name)))
    try:
        settings = Settings().with_overrides(robot)
        make_policy(args.policy, scenario, policy)
        parse_slowed(settings.slowed, None if scenario is None else scenario.n_robots)
    except PolicyError as e:
        raise UsageError(str(e)) from None
    except (ValueError, TypeError) as e:
        raise UsageError(f"--param: {e}") from None
    return settings, policy


def add_loss_arguments(p: argparse.ArgumentParser) -> argparse._ArgumentGroup:
    """--loss and its companions: seeded message loss, the same in both bodies."""
    g = p.add_argument_group("robustness")
    g.add_argument(
        "--loss",
        type=float,
        default=0.0,
        metavar="P",
        help="drop each received gossip (consensus) message with probability P, decided by a "
        "seeded hash of (sender, receiver, iteration, round) (default 0)",
    )
    g.add_argument("--loss-seed", type=int, default=0, metavar="S", help="seed of the loss rules")
    g.add_argument(
        "--loss-kinds",
        default="consensus",
        metavar="K,K",
        help="the message kinds the loss rules apply to (default consensus; any of "
        f"{', '.join(LOSSY_KINDS)})",
    )
    g.add_argument(
        "--loss-burst",
        metavar="ENTER,LEAVE",
        help="bursty Gilbert-Elliott loss: each link turns bad with probability ENTER per "
        "iteration and good again with LEAVE; in a burst everything is lost",
    )
    g.add_argument(
        "--loss-outage",
        metavar="A,B,T0,T1",
        help="the link between robots A and B is down for iterations T0 <= t < T1",
    )
    return g


LOSSY_KINDS = ("consensus", "state", "samples", "sources")


def _numbers(text: str | None, kind: type, name: str) -> tuple | None:
    if text is None:
        return None
    try:
        return tuple(kind(x) for x in text.split(","))
    except ValueError:
        raise UsageError(f"{name}: {text!r} is not a list of {kind.__name__}s") from None


def make_loss(args: argparse.Namespace, n_robots: int) -> LossModel:
    """The loss rules the options ask for, for a team of ``n_robots`` (an outage must name
    two of them)."""
    kinds = frozenset(k.strip() for k in args.loss_kinds.split(",") if k.strip())
    unknown = sorted(kinds - set(LOSSY_KINDS))
    if unknown or not kinds:
        raise UsageError(f"--loss-kinds: must be some of {', '.join(LOSSY_KINDS)}, got {unknown}")
    try:
        loss = LossModel(
            p=args.loss,
            seed=args.loss_seed,
            kinds=kinds,
            burst=_numbers(args.loss_burst, float, "--loss-burst"),
            outage=_numbers(args.loss_outage, int, "--loss-outage"),
        )
    except ValueError as e:
        option = next(
            (f"--loss-{w}" for w in ("seed", "burst", "outage") if str(e).startswith(w)), "--loss"
        )
        raise UsageError(f"{option}: {e}") from None
    if loss.outage is not None and max(loss.outage[:2]) >= n_robots:
        raise UsageError(
            f"--loss-outage: robots {loss.outage[0]} and {loss.outage[1]} are not both in a "
            f"team of {n_robots} (0-{n_robots - 1})"
        )
    return loss


"""The --param names for the commands' --help epilogs."""
