"""Command-line pieces shared by every dias command that takes a scenario.

``dias-sim``, ``dias-agent`` and ``dias-fieldsim`` choose their scenario the
same way, with the same words and the same one-line errors.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fieldsim.generate import DEFAULT_MAP_SIZE, DEFAULT_START_RADIUS, random_scenario
from fieldsim.paper import SET_HELP, SETS, paper_trial
from fieldsim.scenario import MAX_ROBOTS, Scenario
from swarm.cliutil import OneLineParser, UsageError, number

__all__ = ["OneLineParser", "UsageError", "add_scenario_arguments", "load_scenario"]


def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    """--set/--trial, --scenario, --random-sources (with --map-size, --start-radius), and
    --robots and --seed."""
    where = p.add_argument_group("scenario (pick one; default: --set paper3 --trial 0)")
    choice = where.add_mutually_exclusive_group()
    choice.add_argument(
        "--set",
        choices=SETS,
        metavar="NAME",
        help=f"a named scenario set: {SET_HELP}",
    )
    choice.add_argument(
        "--scenario", type=Path, metavar="FILE", help="a scenario JSON file (see the README)"
    )
    choice.add_argument(
        "--random-sources",
        type=int,
        metavar="M",
        help="a random map with M sources, generated from --seed",
    )
    where.add_argument(
        "--map-size",
        type=number(0.0, 10_000.0, above=True),
        metavar="M",
        help=f"a random map's side in metres (default {DEFAULT_MAP_SIZE:g}; the paper's 10 m "
        "map holds 3-7 sources for 3 robots: keep about 18 m^2 per robot for its density)",
    )
    where.add_argument(
        "--start-radius",
        type=number(0.0, 10_000.0, above=True),
        metavar="R",
        help=f"a random map's robots start within R m of a random centre (default "
        f"{DEFAULT_START_RADIUS:g}; a large team needs more, e.g. 4 for 50 robots)",
    )
    where.add_argument(
        "--trial", type=int, metavar="K", help="which trial of the set to run (default 0)"
    )
    where.add_argument(
        "--robots",
        type=int,
        metavar="N",
        help="team size; for a named set or file, the first N of its robot starts "
        "(default: all of them); for a random map, N generated starts (default 3)",
    )
    where.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="S",
        help="seed of the measurement noise, and of the random map (default 0)",
    )


def check_scenario_arguments(args: argparse.Namespace) -> None:
    """Range checks argparse cannot express, each with its own plain message."""
    if args.robots is not None and not 1 <= args.robots <= MAX_ROBOTS:
        raise UsageError(f"--robots must be in 1..{MAX_ROBOTS}, got {args.robots}")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    if args.random_sources is not None and args.random_sources < 1:
        raise UsageError(f"--random-sources must be >= 1, got {args.random_sources}")
    if args.trial is not None and (args.scenario is not None or args.random_sources is not None):
        raise UsageError("--trial only applies to --set")
    for flag, value in (("--map-size", args.map_size), ("--start-radius", args.start_radius)):
        if value is None:
            continue
        if args.random_sources is None:
            raise UsageError(f"{flag} only applies to --random-sources")


def load_scenario(args: argparse.Namespace) -> Scenario:
    """The scenario the options ask for, cut to --robots (raises ScenarioError)."""
    check_scenario_arguments(args)
    if args.random_sources is not None:
        n = 3 if args.robots is None else args.robots
        return random_scenario(
            args.random_sources,
            args.seed,
            n_robots=n,
            map_size=DEFAULT_MAP_SIZE if args.map_size is None else args.map_size,
            start_cluster=DEFAULT_START_RADIUS if args.start_radius is None else args.start_radius,
        )
    if args.scenario is not None:
        scenario = Scenario.load(args.scenario)
    else:
        trial = 0 if args.trial is None else args.trial
        scenario = paper_trial(args.set or "paper3", trial)
    return scenario if args.robots is None else scenario.with_robots(args.robots)


def main(argv: list[str] | None = None) -> int:
    """``python -m fieldsim.cli_args SCENARIO-OPTIONS``: check them, print the team size.

    Launch scripts use it to validate a scenario choice before starting any
    process, and to know how many robots to start.
    """
    import sys

    from fieldsim.scenario import ScenarioError

    p = OneLineParser(prog="dias-scenario", description=main.__doc__)
    add_scenario_arguments(p)
    args = p.parse_args(argv)
    try:
        scenario = load_scenario(args)
    except (UsageError, ScenarioError) as e:
        print(f"dias: error: {e}", file=sys.stderr)
        return 2
    print(scenario.n_robots)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
