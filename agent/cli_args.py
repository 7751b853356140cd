"""Command-line pieces for the robots' algorithm, shared by dias-sim and dias-agent."""

from __future__ import annotations

import argparse
import dataclasses
import textwrap

from agent.estimate.gp import GPSettings
from agent.policies import POLICIES
from agent.settings import DEFAULT_MAX_ITERS, FOUND_RULES, Settings
from fieldsim.cli_args import UsageError
from swarm.loss import LossModel

SETTING_NAMES = textwrap.fill(
    "settings for --param: "
    + ", ".join(f.name for f in dataclasses.fields(Settings) if f.name != "gp")
    + "; GP settings (with the gp. prefix): "
    + ", ".join(f.name for f in dataclasses.fields(GPSettings)),
    78,
    break_on_hyphens=False,
)


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """--policy, --max-iters, -p/--param and --found-rule."""
    run = p.add_argument_group("algorithm")
    run.add_argument(
        "--policy",
        default="dias",
        choices=sorted(POLICIES),
        metavar="NAME",
        help=f"the robots' algorithm: {', '.join(sorted(POLICIES))} (default dias)",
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
        help="change one algorithm setting, e.g. -p beta=3 or -p gp.max_iter=10 "
        "(GP settings take the gp. prefix; repeat for several; names listed below)",
    )
    run.add_argument(
        "--found-rule",
        choices=FOUND_RULES,
        help="when a robot may declare a source: 'authors' (only while seeking it, "
        "the default) or 'paper' (any sample near it); same as -p found_rule=...",
    )


def make_settings(args: argparse.Namespace) -> Settings:
    """Settings from -p and --found-rule (the shortcut wins over a -p found_rule)."""
    if args.max_iters < 1:
        raise UsageError(f"--max-iters must be >= 1, got {args.max_iters}")
    overrides = list(args.param)
    if args.found_rule is not None:
        overrides.append(f"found_rule={args.found_rule}")
    try:
        return Settings().with_overrides(overrides)
    except (ValueError, TypeError) as e:
        raise UsageError(f"--param: {e}") from None


def add_loss_arguments(p: argparse.ArgumentParser) -> argparse._ArgumentGroup:
    """--loss and --loss-seed: seeded loss of gossip messages, the same in both bodies."""
    g = p.add_argument_group("robustness")
    g.add_argument(
        "--loss",
        type=float,
        default=0.0,
        metavar="P",
        help="drop each received gossip (consensus) message with probability P, decided by a "
        "seeded hash of (sender, receiver, iteration, round) (default 0)",
    )
    g.add_argument("--loss-seed", type=int, default=0, metavar="S", help="seed of --loss")
    return g


def make_loss(args: argparse.Namespace) -> LossModel:
    try:
        return LossModel(p=args.loss, seed=args.loss_seed)
    except ValueError as e:
        raise UsageError(f"--loss: {e}") from None
