"""``dias-sim``: run one source-seeking trial in process and save its result and figure.

Exit status: 0 when the run completed (whether or not every source was found:
that is a result, not an error), 1 when the run itself failed (e.g. the field
stopped answering), 2 for bad input, 130 when interrupted.  Every error is one
line on stderr so that scripts and CI logs can show it as is.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import textwrap
from pathlib import Path
from typing import Any, NoReturn

from agent.brain import FieldUnavailable
from agent.gp import GPSettings
from agent.registry import POLICIES
from agent.settings import FOUND_RULES, Settings
from dias.sim import DEFAULT_MAX_ITERS, simulate_with_log
from fieldsim import PAPER_SETS, Scenario, ScenarioError, paper_trial, random_scenario

PROG = "dias-sim"

EPILOG = f"""\
examples:
  {PROG}
      the paper's 3-source set, trial 0, with 3 robots and noise seed 0
  {PROG} --set paper5 --trial 3 --seed 1
      5-source trial 3 with measurement noise seed 1
  {PROG} --random-sources 6 --robots 4 --seed 7 --out runs/r6
      a random 6-source map (generated from seed 7) searched by 4 robots

{{settings}}

exit status: 0 when the run completed, even if not every source was found
(the summary line says how many were); 1 when the run failed; 2 for bad input;
130 when interrupted.
"""


_NAMES = (
    "settings for --param: "
    + ", ".join(f.name for f in dataclasses.fields(Settings) if f.name != "gp")
    + "; GP settings (with the gp. prefix): "
    + ", ".join(f.name for f in dataclasses.fields(GPSettings))
)
EPILOG = EPILOG.replace("{settings}", textwrap.fill(_NAMES, 78, break_on_hyphens=False))


class UsageError(Exception):
    """Bad input from the command line; the message is the one line we print."""


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line, like every other error of the tool."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{PROG}: error: {message} (see {PROG} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The command line; kept separate so that tests and docs can inspect it."""
    p = _Parser(
        prog=PROG,
        description=textwrap.fill(
            "Simulate a team of robots seeking chemical sources (DIAS) on one scenario, "
            "all in this process. Writes result.json and run.png to the output directory "
            "and prints a one-line summary on stdout; progress goes to stderr.",
            78,
        ),
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    where = p.add_argument_group("scenario (pick one; default: --set paper3 --trial 0)")
    choice = where.add_mutually_exclusive_group()
    choice.add_argument(
        "--set",
        choices=PAPER_SETS,
        metavar="NAME",
        help=f"one of the paper's scenario sets: {', '.join(PAPER_SETS)} (3, 5 or 7 sources)",
    )
    choice.add_argument(
        "--scenario", type=Path, metavar="FILE", help="a scenario JSON file (see fieldsim.scenario)"
    )
    choice.add_argument(
        "--random-sources",
        type=int,
        metavar="M",
        help="a random map with M sources, generated from --seed",
    )
    where.add_argument(
        "--trial",
        type=int,
        metavar="K",
        help="which trial of the paper set to run (default 0)",
    )
    run = p.add_argument_group("run")
    run.add_argument(
        "--robots",
        type=int,
        metavar="N",
        help="team size; for a paper set or file, the first N of its robot starts "
        "(default: all of them); for a random map, N generated starts (default 3)",
    )
    run.add_argument(
        "--policy",
        default="dias",
        choices=sorted(POLICIES),
        metavar="NAME",
        help=f"the robots' algorithm: {', '.join(sorted(POLICIES))} (default dias)",
    )
    run.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="S",
        help="seed of the measurement noise, and of the random map (default 0)",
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
    out = p.add_argument_group("output")
    out.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="directory for result.json and run.png "
        "(default runs/<scenario>-s<seed>, e.g. runs/paper3-trial00-s0)",
    )
    out.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    out.add_argument("--no-figure", action="store_true", help="do not draw run.png")
    return p


def _check_numbers(args: argparse.Namespace) -> None:
    """Range checks argparse cannot express, so each gets its own plain message."""
    if args.robots is not None and args.robots < 1:
        raise UsageError(f"--robots must be >= 1, got {args.robots}")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    if args.max_iters < 1:
        raise UsageError(f"--max-iters must be >= 1, got {args.max_iters}")
    if args.random_sources is not None and args.random_sources < 1:
        raise UsageError(f"--random-sources must be >= 1, got {args.random_sources}")
    if args.trial is not None and (args.scenario is not None or args.random_sources is not None):
        raise UsageError("--trial only applies to --set")


def load_scenario(args: argparse.Namespace) -> Scenario:
    """The scenario the options ask for, cut to --robots (raises ScenarioError)."""
    if args.random_sources is not None:
        n = 3 if args.robots is None else args.robots
        return random_scenario(args.random_sources, args.seed, n_robots=n)
    if args.scenario is not None:
        scenario = Scenario.load(args.scenario)
    else:
        trial = 0 if args.trial is None else args.trial
        scenario = paper_trial(args.set or "paper3", trial)
    return scenario if args.robots is None else scenario.with_robots(args.robots)


def make_settings(args: argparse.Namespace) -> Settings:
    """Settings from -p and --found-rule (the shortcut wins over a -p found_rule)."""
    overrides = list(args.param)
    if args.found_rule is not None:
        overrides.append(f"found_rule={args.found_rule}")
    try:
        return Settings().with_overrides(overrides)
    except (ValueError, TypeError) as e:
        raise UsageError(f"--param: {e}") from None


def out_dir(args: argparse.Namespace, scenario: Scenario) -> Path:
    """The output directory, created now so that a bad --out fails before the run."""
    path = args.out or Path("runs") / f"{scenario.name.replace('/', '-')}-s{args.seed}"
    if path.exists() and not path.is_dir():
        raise UsageError(f"--out {path} exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"--out {path}: cannot create ({e.strerror or e})") from None
    return path


def _finite(x: Any) -> Any:
    """The result with NaN/inf replaced by None, so result.json is strict JSON."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


def run(args: argparse.Namespace, scenario: Scenario, settings: Settings, out: Path) -> str:
    """Simulate, write the outputs and return the summary line."""
    from tqdm import tqdm

    bar = tqdm(
        total=args.max_iters,
        desc=scenario.name,
        unit="it",
        file=sys.stderr,
        mininterval=0.5,
        disable=args.quiet,
        leave=True,
    )

    def on_iteration(t: int) -> None:
        bar.update(t + 1 - bar.n)

    try:
        result, log = simulate_with_log(
            scenario,
            policy=args.policy,
            settings=settings,
            seed=args.seed,
            max_iters=args.max_iters,
            on_iteration=on_iteration,
        )
        # the run ends early when every source is found: show the bar complete there
        bar.total = max(bar.n, 1)
        bar.refresh()
    finally:
        bar.close()

    written = [out / "result.json"]
    written[0].write_text(json.dumps(_finite(result), indent=1, allow_nan=False) + "\n")
    if not args.no_figure and log.iterations_run > 0:
        from dias.figures import run_figure

        written.append(out / "run.png")
        mean = log.stitched_mean(log.iterations_run - 1)
        run_figure(result, scenario, mean, log.grid, written[1])
    return summary(result, scenario, written)


def summary(result: dict, scenario: Scenario, written: list[Path]) -> str:
    """The one stdout line: what ran, how it went, where it went."""
    n = scenario.n_robots
    head = (
        f"{result['policy']} on {scenario.name} "
        f"({n} robot{'s' if n != 1 else ''}, seed {result['seed']})"
    )
    total = len(result["sources"])
    if result["all_found"]:
        outcome = f"all {total} sources found in {result['iterations']} iterations"
    else:
        found = sum(s["found_at"] is not None for s in result["sources"])
        outcome = f"found {found} of {total} sources within {result['iterations_run']} iterations"
    wrmse = result["wrmse"][-1] if result["wrmse"] else float("nan")
    return (
        f"{head}: {outcome} (found rule: {result['found_rule']}); final WRMSE {wrmse:.4f}; "
        f"median decision {result['decision_ms_median']:.1f} ms/robot-iteration; "
        f"wrote {', '.join(map(str, written))}"
    )


def sim_main(argv: list[str] | None = None) -> int:
    """Entry point of ``dias-sim``; returns the exit status instead of exiting."""
    try:
        try:
            args = build_parser().parse_args(argv)
            _check_numbers(args)
            scenario = load_scenario(args)
            settings = make_settings(args)
            out = out_dir(args, scenario)
        except (UsageError, ScenarioError) as e:
            print(f"{PROG}: error: {e}", file=sys.stderr)
            return 2
        except SystemExit as e:  # argparse: --help (0) or a usage error (2)
            return e.code if isinstance(e.code, int) else 2
        try:
            line = run(args, scenario, settings, out)
        except (FieldUnavailable, OSError) as e:
            print(f"{PROG}: error: run failed: {e}", file=sys.stderr)
            return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(sim_main())
