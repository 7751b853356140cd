"""The ``dias-bench`` command: parse, run what is missing, write the outputs.

Exit status: 0 when the benchmark completed, 1 when some trials failed to run, 2 for bad
input, 130 when interrupted (what finished is kept).
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import textwrap
from pathlib import Path

from agent.cli_args import add_loss_arguments, setting_names
from agent.presets import PRESETS
from agent.settings import DEFAULT_MAX_ITERS, STOPS
from dias.bench.runner import Interrupted, run_tasks
from dias.bench.store import TRIALS_FILE, open_records, read_records
from dias.bench.table import iterations_csv, table_md
from dias.bench.tasks import (
    DEFAULT_TRIALS,
    PROG,
    QUICK_MAX_ITERS,
    QUICK_TRIALS,
    Task,
    make_tasks,
)
from fieldsim import ScenarioError
from fieldsim.paper import SET_HELP
from swarm.cliutil import OneLineParser, add_config_argument, make_out_dir, run_tool, runs_dir

EPILOG = """\
examples:
  dias-bench --algorithms dias,greedybo --sets paper3,paper5 --trials 30 --out runs/b1
      the first 30 trials of two paper sets, for two algorithms
  dias-bench --sets hard4,hard6,hard8 --max-iters 300 --out runs/hard
      our hard sets (sources close together, the team in a corner; no
      authors' figures to compare with)
  dias-bench --scenario-dir my_maps --algorithms dias --out runs/b2
      every my_maps/*.json scenario, as one set named my_maps
  dias-bench --quick --out runs/ci
      3 trials per set, at most 300 iterations: a smoke test

Rerunning a command with the same --out runs only the trials not yet in
OUT/trials.jsonl; OUT/table.md, OUT/iterations.csv (one row per trial) and
OUT/fig2.png are made from all of them.

{settings}

exit status: 0 when the benchmark completed (failing to find every source is a
result); 1 when some trials failed to run; 2 for bad input; 130 when
interrupted (finished trials are kept).
"""


def build_parser() -> argparse.ArgumentParser:
    """The command line; kept separate so that tests and docs can inspect it."""
    from agent.policies import POLICIES

    p = OneLineParser(
        prog=PROG,
        description=textwrap.fill(
            "Run algorithms x scenario sets x trials in worker processes, append each "
            "finished trial to OUT/trials.jsonl, and write the paper's Table I (OUT/table.md, "
            "with the authors' figures beside ours on the paper sets) and Fig. 2 "
            "(OUT/fig2.png).",
            78,
        ),
        epilog=lambda: EPILOG.replace("{settings}", setting_names()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_argument(p, "the policy (--algorithms), its settings and the seed")
    what = p.add_argument_group("what to run")
    what.add_argument(
        "--algorithms",
        metavar="A,B,...",
        help=f"comma list of policies: {', '.join(POLICIES)} (default: all)",
    )
    what.add_argument(
        "--sets",
        metavar="S,T,...",
        help=f"comma list of named sets: {SET_HELP} (default: the paper's, "
        "or none with --scenario-dir)",
    )
    what.add_argument(
        "--scenario-dir",
        type=Path,
        metavar="DIR",
        help="also run every DIR/*.json scenario (sorted), as one set named after DIR",
    )
    what.add_argument(
        "--trials",
        metavar="N|A-B",
        help=f"the first N trials of each set (default {DEFAULT_TRIALS}; capped at the set's "
        "size), or the trials A to B inclusive",
    )
    what.add_argument(
        "--seed", type=int, default=0, metavar="S", help="measurement noise seed (default 0)"
    )
    what.add_argument(
        "--max-iters",
        type=int,
        metavar="N",
        help=f"iteration cap per trial (default {DEFAULT_MAX_ITERS}, the authors'); "
        "a trial that hits it counts as N iterations and a failure",
    )
    what.add_argument(
        "-p",
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="change one setting for every run that has it, e.g. -p beta=3 (repeatable)",
    )
    what.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        help="a named bundle of -p settings, before your own: 'authors' runs DIAS as its "
        "authors did (docs/algorithm.md)",
    )
    what.add_argument(
        "--stop",
        choices=STOPS,
        help="when a trial ends: 'supervisor' (every source found; the default) or 'self' "
        "(the robots agree that nothing is left); same as -p stop=...",
    )
    what.add_argument(
        "--quick",
        action="store_true",
        help=f"{QUICK_TRIALS} trials per set and --max-iters {QUICK_MAX_ITERS}, "
        "unless given explicitly",
    )
    add_loss_arguments(p)
    add_run_options(
        p.add_argument_group("how"),
        "bench",
        "trials.jsonl, table.md, iterations.csv and fig2.png",
        "fig2.png",
    )
    return p


def add_run_options(group, out: str, outputs: str, figure: str) -> None:
    """--runtime, --jobs, --out (default ``out`` under :func:`~swarm.cliutil.runs_dir`),
    --quiet and --no-figure: how a benchmark or a study runs."""
    group.add_argument(
        "--runtime",
        choices=("sim", "zenoh"),
        default="sim",
        help="sim: every trial in process (fast); zenoh: every trial as a real swarm, one "
        "process per robot over Zenoh on loopback, through deploy/local.sh (default sim)",
    )
    group.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        metavar="N",
        help="worker processes (default: all cores, here %(default)s); 1 runs in this process",
    )
    group.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the trials on a Dask distributed cluster instead: its scheduler's "
        "address (tcp://host:8786) or scheduler file (dask scheduler --scheduler-file); "
        "every worker needs this dias installed (pip install 'dias[cluster]').  The "
        "records, resume and progress stay here; a dead worker's trials are run again",
    )
    group.add_argument(
        "--out",
        type=Path,
        default=runs_dir() / out,
        metavar="DIR",
        help=f"where {outputs} go (default runs/{out}; inside a Python project, "
        f"~/.local/share/dias/runs/{out})",
    )
    group.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    group.add_argument("--no-figure", action="store_true", help=f"do not draw {figure}")


def run_missing(
    tasks: list[Task],
    out: Path,
    jobs: int,
    quiet: bool,
    prog: str = PROG,
    scheduler: str | None = None,
) -> tuple[dict[str, dict], list[tuple[Task, BaseException]]] | int:
    """Run the ``tasks`` not yet recorded in ``out/trials.jsonl``; every record there by
    key, and the failures; or 130 when interrupted (what finished is kept).  Notes go to
    stderr under ``prog``'s name."""
    path = out / TRIALS_FILE
    have, bad = read_records(path)
    if bad:
        print(f"{prog}: note: ignored {bad} unreadable line(s) in {path}", file=sys.stderr)
    todo = [t for t in tasks if t.key not in have]
    if len(todo) < len(tasks):
        print(
            f"{prog}: note: {len(tasks) - len(todo)} of {len(tasks)} trials already in {path}; "
            f"running {len(todo)}",
            file=sys.stderr,
        )
    failures: list[tuple[Task, BaseException]] = []
    if todo:
        with open_records(path) as sink:
            try:
                _, failures = run_tasks(todo, jobs, sink, quiet, prog, scheduler)
            except Interrupted:
                print(
                    f"{prog}: interrupted; finished trials are kept in {path} "
                    "(rerun the same command to resume)",
                    file=sys.stderr,
                )
                return 130
        have, _ = read_records(path)
    return have, failures


def report_failures(failures: list[tuple[Task, BaseException]], prog: str = PROG) -> int:
    """One line for the trials that failed to run; the exit status (1, or 0 if none)."""
    if not failures:
        return 0
    task, err = failures[0]
    print(
        f"{prog}: error: {len(failures)} trial(s) failed to run (first: {task.algorithm} on "
        f"{task.scenario.name}: {' '.join(str(err).split()) or type(err).__name__}); "
        "rerun to retry them",
        file=sys.stderr,
    )
    return 1


def bench(args: argparse.Namespace, command: str) -> int | str:
    """Run what is missing, then write the outputs from every matching record."""
    tasks, max_iters, algorithms = make_tasks(args)
    out = make_out_dir(args.out)
    ran = run_missing(tasks, out, args.jobs, args.quiet, scheduler=args.scheduler)
    if isinstance(ran, int):
        return ran
    have, failures = ran
    records = [have[t.key] for t in tasks if t.key in have]
    sets = list(dict.fromkeys(t.set for t in tasks))
    figure = not args.no_figure and bool(records)
    text, summary = table_md(
        records, algorithms, sets, max_iters, command, figure=figure, preset=args.preset
    )
    (out / "table.md").write_text(text, encoding="utf-8")
    (out / "iterations.csv").write_text(iterations_csv(records, algorithms, sets), encoding="utf-8")
    written = [out / "table.md", out / "iterations.csv"]
    if figure:
        from dias.bench.figure import fig2

        fig2(records, algorithms, sets, max_iters, out / "fig2.png")
        written.append(out / "fig2.png")
    print(summary)
    print(f"{len(records)} trials; wrote {', '.join(map(str, written))}")
    return report_failures(failures)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``dias-bench``; returns the exit status instead of exiting."""
    words = sys.argv[1:] if argv is None else list(argv)
    command = shlex.join([PROG, *words])
    return run_tool(
        PROG,
        build_parser(),
        words,
        lambda args: bench(args, command),
        bad_input=(ScenarioError,),
        config=lambda rf, _: rf.for_bench(),
    )
