"""The trials of a study's point, as ``dias-bench`` would make them from the study's own
options, so that every study runs its trials the same way (and where --runtime says)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from dias.bench.cli import build_parser as bench_parser
from dias.bench.tasks import Task, make_tasks


def bench_tasks(
    args: argparse.Namespace, params: Sequence[str] = (), options: Sequence[str] = ()
) -> list[Task]:
    """The trials of ``args``' --policy, --sets, --trials, --seed, --max-iters, --jobs and
    --runtime, with the benchmark ``options`` and the settings ``params`` (then ``-p``'s)."""
    argv = ["--algorithms", args.policy, "--sets", args.sets, "--seed", str(args.seed)]
    argv += ["--max-iters", str(args.max_iters), "--jobs", str(args.jobs)]
    argv += ["--runtime", args.runtime, *options]
    if args.trials:
        argv += ["--trials", args.trials]
    for item in [*params, *args.param]:
        argv += ["-p", item]
    return make_tasks(bench_parser().parse_args(argv))[0]
