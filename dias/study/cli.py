"""The ``dias-study`` command: sweeps over benchmark trials, one subcommand per study.

Exit status: 0 when the study completed, 1 when some trials failed to run, 2 for bad
input, 130 when interrupted (finished trials are kept and a rerun resumes).
"""

from __future__ import annotations

import argparse
import shlex
import sys
import textwrap

from dias.bench.cli import add_run_options, report_failures, run_missing
from dias.study import confirm, loss, stop
from fieldsim import ScenarioError
from fieldsim.paper import SET_HELP
from swarm.cliutil import OneLineParser, add_config_argument, expand, make_out_dir, run_tool
from swarm.runfile import RunFileError

PROG = "dias-study"
ALL_SETS = "paper3,paper5,paper7,hard4,hard6,hard8"
LOSS_SETS = "paper3,swarm6,swarm10"

EPILOG = """\
examples:
  dias-study loss --out runs/loss
      DIAS under gossip loss 0-0.8 and t_c 1, 5, 10 on paper3 and the 6- and
      10-robot swarms, 3 trials each, and the other loss models (135 trials,
      about 8 minutes on 2 cores)
  dias-study loss --sets swarm10 --trials 20 --losses 0,0.2 --rounds 5 \\
          --models none --out runs/loss-swarm10
      more trials where it matters: ten robots, 20% gossip loss
  dias-study loss --runtime zenoh --sets paper3 --trials 3 --losses 0,0.2 \\
          --rounds 5 --models none --out runs/loss-zenoh
      the same study over real processes, one per robot
  dias-study stop --out runs/stop
      DIAS+ with -p stop=self for stop_beta 0, 1 and 2 on every paper and
      hard trial (540 trials, about 40 minutes on 2 cores)
  dias-study stop --trials 5 --betas 1,2 --out runs/stop-small
      the first 5 trials of each set, two confidences
  dias-study confirm --out runs/confirm
      DIAS with sources confirmed by the field and from measurements alone, on
      paper3, paper5 and paper7, 30 trials each (180 trials, about 40 minutes
      on 2 cores)

The trials are dias-bench's, recorded in OUT/trials.jsonl: rerunning with the
same --out runs only what is missing.
"""


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description="Sweeps over benchmark trials, each writing a table and a figure.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="study", required=True, metavar="STUDY", parser_class=OneLineParser)
    s = _study_parser(
        sub,
        stop,
        "--stop self: sources missed at stop and overrun, against the confidence",
        policy="dias_plus",
        sets=ALL_SETS,
        trials=None,
        trials_help="trials of each set (default: 30)",
    )
    s.add_argument(
        "--betas",
        default="0,1,2",
        metavar="B,...",
        help="the stop_beta values to compare (default 0,1,2)",
    )
    s.add_argument(
        "--max-iters",
        type=int,
        default=400,
        metavar="N",
        help="iteration cap per trial (default 400)",
    )
    _trial_options(s, "another setting for every trial, e.g. -p stop_cover=1.5")
    add_run_options(s, "stop", "trials.jsonl, stop.md and stop.png", "stop.png")
    _loss_parser(sub)
    c = _study_parser(
        sub,
        confirm,
        "-p confirm=measured: false declarations and what it costs, against the field",
        policy="dias",
        sets="paper3,paper5,paper7",
        trials="30",
        trials_help="trials of each set (default 30)",
    )
    c.add_argument(
        "--max-iters", type=int, default=400, metavar="N", help="iteration cap (default 400)"
    )
    _trial_options(c, "another setting for every trial, e.g. -p confirm_level=0.05")
    add_run_options(c, "confirm", "trials.jsonl, confirm.md and confirm.png", "confirm.png")
    return p


def _study_parser(
    sub,
    module,
    help: str,
    *,
    policy: str,
    sets: str,
    trials: str | None,
    trials_help: str,
    **kwargs,
) -> argparse.ArgumentParser:
    """A study's subparser, named after its module, described by its module's docstring
    (second paragraph), with --policy, --sets and --trials."""
    s = sub.add_parser(
        module.__name__.rsplit(".", 1)[-1],
        help=help,
        description=textwrap.fill(
            module.__doc__.split("\n\n")[1].replace("\n", " ").replace("``", "`"), 78
        ),
        **kwargs,
    )
    add_config_argument(s, "the policy, its settings and the seed (after STUDY)")
    s.add_argument("--policy", default=policy, help=f"the robots' policy (default {policy})")
    s.add_argument(
        "--sets", default=sets, metavar="S,T,...", help=f"named sets: {SET_HELP} (default {sets})"
    )
    s.add_argument("--trials", default=trials, metavar="N|A-B", help=trials_help)
    return s


def _trial_options(s: argparse.ArgumentParser, param_help: str) -> None:
    """--seed and -p, as every study passes them to its trials."""
    s.add_argument("--seed", type=int, default=0, metavar="S", help="noise seed (default 0)")
    s.add_argument(
        "-p", "--param", action="append", default=[], metavar="NAME=VALUE", help=param_help
    )


def _loss_parser(sub) -> None:
    s = _study_parser(
        sub,
        loss,
        "consensus disagreement and search cost against message loss and t_c",
        policy="dias",
        sets=LOSS_SETS,
        trials="3",
        trials_help="trials of each set (default 3)",
        epilog="loss models (--models):\n"
        + "\n".join(f"  {k:7} {v}" for k, v in loss.MODEL_HELP.items()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    s.add_argument(
        "--losses",
        default="0,0.2,0.5,0.8",
        metavar="P,...",
        help="independent gossip loss rates (default 0,0.2,0.5,0.8)",
    )
    s.add_argument(
        "--rounds", default="1,5,10", metavar="T,...", help="t_c values (default 1,5,10)"
    )
    s.add_argument(
        "--models",
        default="kinds,burst,outage",
        metavar="M,...",
        help="the other loss models, run at the middle t_c and loss, or none "
        "(default kinds,burst,outage)",
    )
    s.add_argument(
        "--wrmse-at",
        default="20,40",
        metavar="T,...",
        help="iterations at which the WRMSE is reported (default 20,40)",
    )
    s.add_argument(
        "--max-iters", type=int, default=150, metavar="N", help="iteration cap (default 150)"
    )
    s.add_argument("--loss-seed", type=int, default=0, metavar="S", help="loss seed (default 0)")
    _trial_options(s, "another setting for every trial, e.g. -p gossip_timeout=0.5")
    add_run_options(s, "loss", "trials.jsonl, loss.md, loss.png", "loss.png")


def _study(args, groups: dict, name: str, summarise, table, draw, line) -> int:
    """Run the trials of ``groups`` (a point -> its tasks) not yet in OUT/trials.jsonl,
    then write OUT/<name>.md (``table``) and OUT/<name>.png (``draw``) from the rows that
    ``summarise`` makes of every record, and print a ``line`` per row."""
    out = make_out_dir(args.out)
    tasks = [t for ts in groups.values() for t in ts]
    ran = run_missing(tasks, out, args.jobs, args.quiet, PROG, args.scheduler)
    if isinstance(ran, int):
        return ran
    have, failures = ran
    rows = summarise(have)
    (out / f"{name}.md").write_text(table(rows), encoding="utf-8")
    written = [out / f"{name}.md"]
    if not args.no_figure and rows:
        draw(rows, out / f"{name}.png")
        written.append(out / f"{name}.png")
    for r in rows:
        print(line(r))
    print(f"wrote {', '.join(map(str, written))}")
    return report_failures(failures, PROG)


def loss_study(args: argparse.Namespace, command: str) -> int:
    by_point = loss.study_tasks(args)  # checks --max-iters, the bound of --wrmse-at
    at = loss._numbers(args.wrmse_at, int, "wrmse-at", 1, args.max_iters)
    return _study(
        args,
        by_point,
        "loss",
        lambda have: loss.summarise(by_point, have, at),
        lambda rows: loss.table_md(rows, command, at, args.max_iters),
        loss.figure,
        lambda r: (
            f"{r.set} {r.point.label} t_c={r.point.rounds}: found all in {r.found_all}/"
            f"{r.trials}, {r.iterations:.1f} iterations ({r.vs_lossless:.2f}x lossless), "
            f"c_k disagreement left {r.c_k:.3f}"
        ),
    )


def stop_study(args: argparse.Namespace, command: str) -> int:
    by_beta = stop.study_tasks(args)
    return _study(
        args,
        by_beta,
        "stop",
        lambda have: stop.summarise(by_beta, have, args.max_iters),
        lambda rows: stop.table_md(rows, command, args.max_iters),
        stop.figure,
        lambda r: (
            f"stop_beta={r.beta:g} {r.group}: {r.missed}/{r.trials} stopped with a source "
            f"missed, {r.capped} reached the cap, mean overrun {r.overrun:.1f}"
        ),
    )


def confirm_study(args: argparse.Namespace, command: str) -> int:
    by_rule = confirm.study_tasks(args)
    return _study(
        args,
        by_rule,
        "confirm",
        lambda have: confirm.summarise(by_rule, have),
        lambda rows: confirm.table_md(rows, command, args.max_iters),
        confirm.figure,
        lambda r: (
            f"{r.set} confirmed by {r.rule}: all found in {r.all_found}/{r.trials}, "
            f"{r.iterations_mean:.1f} iterations, {r.false} false of {r.declarations} "
            f"declarations, {r.missed} sources missed"
        ),
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``dias-study``; returns the exit status instead of exiting."""
    words = sys.argv[1:] if argv is None else list(argv)
    command = shlex.join([PROG, *words])
    studies = {"stop": stop_study, "loss": loss_study, "confirm": confirm_study}
    if words and words[0] in studies:  # --config FILE: the file's options after STUDY
        try:
            words = [words[0], *expand(words[1:], lambda rf, _: rf.for_study())]
        except RunFileError as e:
            print(f"{PROG}: error: {e}", file=sys.stderr)
            return 2
    return run_tool(
        PROG,
        build_parser(),
        words,
        lambda a: studies[a.study](a, command),
        bad_input=(ScenarioError,),
    )
