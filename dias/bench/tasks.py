"""What a ``dias-bench`` command asks for, as trials keyed by their inputs.

A key is the canonical JSON of everything that decides a trial's result, so that equal
keys mean equal runs and the record file can tell what is already done.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from agent.presets import preset_assignments
from agent.settings import DEFAULT_MAX_ITERS, Settings
from dias.bench.authors import authors_entry
from fieldsim import PAPER_SETS, SETS, Scenario, n_trials, paper_trial
from fieldsim.paper import authors_results
from fieldsim.scenario import fingerprint
from swarm.cliutil import UsageError
from swarm.link.loss import LossModel

PROG = "dias-bench"
QUICK_TRIALS = 3
QUICK_MAX_ITERS = 300
DEFAULT_TRIALS = 30


@dataclass(frozen=True)
class Task:
    """One trial to run: everything a worker needs, and the key it is recorded under."""

    algorithm: str
    set: str
    trial: int
    scenario: Scenario
    seed: int
    max_iters: int
    settings: tuple[tuple[str, str], ...]  # -p robot settings, as (name, raw value)
    params: tuple[tuple[str, str], ...]  # -p parameters of this algorithm's policy
    loss: LossModel
    runtime: str  # "sim" in process, "zenoh" one process per robot (deploy/local.sh)
    key: str
    expected: float


def _comma_list(text: str, allowed: Iterable[str], what: str) -> list[str]:
    allowed = list(allowed)
    names = [x.strip() for x in text.split(",") if x.strip()]
    if not names:
        raise UsageError(f"--{what} is empty")
    unknown = [x for x in names if x not in allowed]
    if unknown:
        raise UsageError(
            f"--{what}: unknown {', '.join(map(repr, unknown))} (choose from {', '.join(allowed)})"
        )
    return list(dict.fromkeys(names))


def parse_trials(text: str) -> tuple[int, int | None]:
    """``N`` -> (0, N) (the first N), ``A-B`` -> (A, B + 1); (start, stop or None)."""
    m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", text)
    if not m:
        raise UsageError(f"--trials must be N or A-B, got {text!r}")
    if m.group(2) is None:
        n = int(m.group(1))
        if n < 1:
            raise UsageError(f"--trials must be >= 1, got {n}")
        return 0, n
    lo, hi = int(m.group(1)), int(m.group(2))
    if hi < lo:
        raise UsageError(f"--trials {text}: the range is empty")
    return lo, hi + 1


@dataclass(frozen=True)
class Overrides:
    """The -p assignments split for the runs: the robot settings, each algorithm's own
    parameters, and, for the keys, each algorithm's differences from its defaults (so that
    ``beta=2`` and no -p, or ``beta=3`` and ``beta=3.0``, make the same key)."""

    settings: tuple[tuple[str, str], ...]
    params: dict[str, tuple[tuple[str, str], ...]]
    keyed: dict[str, dict[str, Any]]


def split_overrides(items: list[str], algorithms: list[str], example: Scenario) -> Overrides:
    """Check every -p now: a robot setting applies to every algorithm, a policy parameter
    to those that have it (a note says which), and a name no algorithm has is an error."""
    from agent.cli_args import split_params
    from agent.params import tunables
    from agent.policies import make_policy

    robot, policy = split_params(items)
    try:
        settings = Settings().with_overrides(robot)
        defaults = {a: tunables(make_policy(a, example)) for a in algorithms}
    except (ValueError, TypeError) as e:
        raise UsageError(f"--param: {e}") from None
    base, new = _flat(Settings().to_dict()), _flat(settings.to_dict())
    robot_diff = {k: v for k, v in new.items() if base.get(k) != v}
    for name, _ in policy:
        takers = [a for a in algorithms if name in defaults[a]]
        if not takers:
            raise UsageError(f"--param: no algorithm of this benchmark has a parameter {name!r}")
        if len(takers) < len(algorithms):
            print(f"{PROG}: note: -p {name} applies to {', '.join(takers)} only", file=sys.stderr)
    params: dict[str, tuple[tuple[str, str], ...]] = {}
    keyed: dict[str, dict[str, Any]] = {}
    for a in algorithms:
        mine = tuple((n, raw) for n, raw in policy if n in defaults[a])
        try:
            configured = tunables(make_policy(a, example, mine))
        except (ValueError, TypeError) as e:
            raise UsageError(f"--param: {e}") from None
        diff = {k: v for k, v in configured.items() if defaults[a][k] != v}
        params[a] = mine
        keyed[a] = json.loads(json.dumps({**robot_diff, **diff}))
    return Overrides(tuple(robot), params, keyed)


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = list(v) if isinstance(v, tuple) else v
    return out


def make_key(
    algorithm: str,
    set_name: str,
    trial: int,
    scenario: Scenario,
    seed: int,
    max_iters: int,
    overrides: dict[str, Any],
    loss: LossModel | None = None,
    runtime: str = "sim",
) -> str:
    """The canonical JSON of a trial's inputs: equal strings, equal runs.  The loss rules
    are in it only when they can drop something, and the runtime only when it is Zenoh, so
    the keys of lossless in-process trials stay as they were."""
    key = {
        "algorithm": algorithm,
        "set": set_name,
        "trial": trial,
        "scenario": scenario.name,
        "scenario_sha": fingerprint(scenario),
        "seed": seed,
        "max_iters": max_iters,
        "settings": overrides,
    }
    if loss is not None and loss.active:
        key["loss"] = loss.to_dict()
    if runtime != "sim":
        key["runtime"] = runtime
    return canonical(key)


def canonical(key: Any) -> str:
    """One string per key object (sorted, compact), to compare a line's key with a task's."""
    if not isinstance(key, dict):
        raise TypeError("a key is a JSON object")
    return json.dumps(key, sort_keys=True, separators=(",", ":"), allow_nan=False)


def load_sets(args: argparse.Namespace) -> dict[str, list[tuple[int, Scenario]]]:
    """The chosen sets as (trial, scenario) lists, cut to --trials (raises UsageError)."""
    start, stop = parse_trials(args.trials) if args.trials else (0, None)
    if stop is None:
        stop = QUICK_TRIALS if args.quick else DEFAULT_TRIALS
    if args.sets is not None:
        names = _comma_list(args.sets, SETS, "sets")
    else:  # the hard sets are opt-in
        names = [] if args.scenario_dir is not None else list(PAPER_SETS)
    pools: dict[str, list[Callable[[], Scenario]]] = {
        name: [partial(paper_trial, name, t) for t in range(n_trials(name))] for name in names
    }
    files: list[Path] = []
    if args.scenario_dir is not None:
        d = args.scenario_dir
        if not d.is_dir():
            raise UsageError(f"--scenario-dir {d} is not a directory")
        files = sorted(d.glob("*.json"))
        if not files:
            raise UsageError(f"--scenario-dir {d} has no *.json scenario files")
        dir_name = d.resolve().name or "scenarios"
        if dir_name in pools:
            raise UsageError(f"--scenario-dir {d}: its name {dir_name!r} is already a set")
        pools[dir_name] = [partial(Scenario.load, f) for f in files]
    sets: dict[str, list[tuple[int, Scenario]]] = {}
    notes = []
    for name, pool in pools.items():
        chosen = list(range(len(pool)))[start:stop]
        if args.trials and (stop > len(pool) or not chosen):
            notes.append(
                f"{PROG}: note: {name} has {len(pool)} trials (0-{len(pool) - 1}); "
                f"running {len(chosen)} of them"
            )
        if not chosen:
            continue
        sets[name] = [(t, pool[t]()) for t in chosen]
    if not sets:
        raise UsageError(f"--trials {args.trials}: no set has trials in that range")
    for note in notes:
        print(note, file=sys.stderr)
    return sets


def expected_cost(algorithm: str, set_name: str, scenario: Scenario) -> float:
    """A rough cost (robot-iterations) to start the longest trials first, so that the last
    worker does not finish long after the others."""
    known = authors_entry(authors_results()["results"], set_name, algorithm) or {}
    return float(known.get("iterations_mean") or 20 * scenario.n_sources) * scenario.n_robots


def make_tasks(args: argparse.Namespace) -> tuple[list[Task], int, tuple[str, ...]]:
    """Every (algorithm, set, trial) the command asks for, in table order."""
    from agent.cli_args import make_loss
    from agent.policies import POLICIES

    if args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1, got {args.jobs}")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    max_iters = args.max_iters
    if max_iters is None:
        max_iters = QUICK_MAX_ITERS if args.quick else DEFAULT_MAX_ITERS
    if max_iters < 1:
        raise UsageError(f"--max-iters must be >= 1, got {max_iters}")
    if args.algorithms is not None:
        algorithms = _comma_list(args.algorithms, POLICIES, "algorithms")
    else:
        algorithms = list(POLICIES)
    sets = load_sets(args)
    loss = make_loss(args, min(sc.n_robots for trials in sets.values() for _, sc in trials))
    if args.runtime == "zenoh":
        from dias.bench.over_zenoh import check_available

        check_available()
    example = next(iter(sets.values()))[0][1]
    stop = [f"stop={args.stop}"] if args.stop else []
    overrides = split_overrides(
        preset_assignments(args.preset) + list(args.param) + stop, algorithms, example
    )
    tasks = [
        Task(
            algorithm=a,
            set=s,
            trial=t,
            scenario=sc,
            seed=args.seed,
            max_iters=max_iters,
            settings=overrides.settings,
            params=overrides.params[a],
            loss=loss,
            runtime=args.runtime,
            key=make_key(a, s, t, sc, args.seed, max_iters, overrides.keyed[a], loss, args.runtime),
            expected=expected_cost(a, s, sc),
        )
        for a in algorithms
        for s, trials in sets.items()
        for t, sc in trials
    ]
    return tasks, max_iters, tuple(algorithms)
