"""``dias-sim``: run one source-seeking trial in process and save its result and figure.

Exit status: 0 when the run completed (whether or not every source was found:
that is a result, not an error), 1 when the run itself failed (e.g. the field
stopped answering), 2 for bad input, 130 when interrupted.  Every error is one
line on stderr so that scripts and CI logs can show it as is.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

from agent.cli_args import (
    Assignments,
    add_loss_arguments,
    add_run_arguments,
    make_loss,
    make_settings,
    setting_names,
)
from agent.policy import DECLARING_MODE, PolicyError
from agent.settings import Settings
from dias.mcaplog import LogClock, McapLog
from dias.outcome import outcome
from dias.progress import ProgressBar
from dias.result import write_outputs
from dias.sim import mcap_recorder, run_name, simulate_with_log
from dias.view.live import LiveView, ViewError, add_view_argument, open_view
from dias.view.stream import Sink, Stream, recording_sink
from fieldsim import Scenario, ScenarioError
from fieldsim.cli_args import OneLineParser, UsageError, add_scenario_arguments, load_scenario
from swarm.cliutil import (
    RunFailed,
    add_config_argument,
    make_out_dir,
    number,
    run_tool,
    runs_dir,
)
from swarm.link.loss import LossModel
from swarm.wire import keys
from swarm.wire.messages import SOURCES, Message

PROG = "dias-sim"

EPILOG = """\
examples:
  dias-sim
      the paper's 3-source set, trial 0, with 3 robots and noise seed 0
  dias-sim --set paper5 --trial 3 --seed 1
      5-source trial 3 with measurement noise seed 1
  dias-sim --random-sources 6 --robots 4 --seed 7 --out runs/r6
      a random 6-source map (generated from seed 7) searched by 4 robots

{settings}

exit status: 0 when the run completed, even if not every source was found
(the summary line says how many were); 1 when the run failed; 2 for bad input;
130 when interrupted.
"""


def build_parser() -> argparse.ArgumentParser:
    """The command line; kept separate so that tests and docs can inspect it."""
    p = OneLineParser(
        prog=PROG,
        description=textwrap.fill(
            "Simulate a team of robots seeking chemical sources (DIAS) on one scenario, "
            "all in this process. Writes result.json and run.png to the output directory "
            "and prints a one-line summary on stdout; progress goes to stderr.",
            78,
        ),
        epilog=lambda: EPILOG.replace("{settings}", setting_names()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_argument(p, "the scenario and the algorithm")
    add_scenario_arguments(p)
    add_run_arguments(p)
    add_loss_arguments(p)
    p.add_argument(
        "--kill",
        type=kill_spec,
        action="append",
        default=[],
        metavar="ROBOT@T",
        help="robot ROBOT fails after iteration T (it ran iterations 1..T), as a killed "
        "process does: it reports nothing more and the others search on; repeatable, one "
        "per robot.  result.json lists it under robots_lost",
    )
    p.add_argument(
        "--restart",
        type=kill_spec,
        action="append",
        default=[],
        metavar="ROBOT@T",
        help="start robot ROBOT, killed earlier by --kill, again once the swarm has run T "
        "iterations: it rejoins the running swarm as dias-agent --rejoin does, a few "
        "iterations on (result.json: robots_rejoined)",
    )
    out = p.add_argument_group("output")
    out.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="directory for result.json and run.png "
        "(default runs/<scenario>-s<seed>, e.g. runs/paper3-trial00-s0; inside a Python "
        "project, ~/.local/share/dias/runs/... instead)",
    )
    out.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    out.add_argument("--no-figure", action="store_true", help="do not draw run.png")
    out.add_argument(
        "--record",
        type=Path,
        metavar="FILE",
        help="also record every message to FILE (MCAP), as dias-recorder would over Zenoh, "
        "with the viewer's channels in Foxglove's schemas; dias-report FILE scores it again",
    )
    add_view_argument(out)
    out.add_argument(
        "--view-rate",
        type=number(0),
        default=4.0,
        metavar="IT/S",
        help="with --view, at most this many iterations a second, so that a person can follow "
        "(default 4; 0: as fast as it computes); the result does not depend on it",
    )
    return p


def kill_spec(text: str) -> tuple[int, int]:
    """--kill ROBOT@T: two integers, T >= 1 (the robot's range is checked with the scenario)."""
    robot, at, t = text.partition("@")
    if not (at and robot.isdigit() and t.isdigit() and int(t) >= 1):
        raise argparse.ArgumentTypeError(f"expected ROBOT@T, e.g. 1@10 (T >= 1), got {text!r}")
    return int(robot), int(t)


class Pace:
    """Sleeps so that successive calls are at least 1/rate seconds apart (rate 0: never)."""

    def __init__(self, rate: float) -> None:
        self.period = 1.0 / rate if rate > 0 else 0.0
        self.next = time.monotonic()

    def __call__(self) -> None:
        if self.period:
            self.next = max(self.next + self.period, time.monotonic())
            time.sleep(max(0.0, self.next - time.monotonic()))


def check_failures(
    args: argparse.Namespace, n_robots: int
) -> tuple[dict[int, int], dict[int, int]]:
    """--kill and --restart as robot -> iteration, checked against the team, the cap and
    each other (a robot restarts only after it was killed)."""
    found: list[dict[int, int]] = []
    for option, given in (("--kill", args.kill), ("--restart", args.restart)):
        out: dict[int, int] = {}
        for robot, t in given:
            if robot >= n_robots:
                raise UsageError(f"{option} {robot}@{t}: the swarm has robots 0-{n_robots - 1}")
            if t >= args.max_iters:
                raise UsageError(
                    f"{option} {robot}@{t}: the run stops after {args.max_iters} iterations"
                )
            if robot in out:
                raise UsageError(f"{option}: robot {robot} is given twice")
            out[robot] = t
        found.append(out)
    kills, restarts = found
    for robot, t in restarts.items():
        if not kills.get(robot, t) < t:
            raise UsageError(f"--restart {robot}@{t}: needs --kill {robot}@T with T < {t}")
    return kills, restarts


def out_dir(args: argparse.Namespace, scenario: Scenario) -> Path:
    """The output directory, created now so that a bad --out fails before the run."""
    return make_out_dir(args.out or runs_dir() / f"{scenario.name.replace('/', '-')}-s{args.seed}")


def open_recording(path: Path) -> McapLog:
    """The --record file, opened now so that a bad path fails before the run."""
    if path.is_dir():
        raise UsageError(f"--record {path} is a directory")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return McapLog(path)
    except OSError as e:
        raise UsageError(f"--record {path}: cannot write ({e.strerror or e})") from None


def run(
    args: argparse.Namespace,
    scenario: Scenario,
    config: tuple[Settings, Assignments],
    out: Path,
    loss: LossModel,
    recording: McapLog | None = None,
    failures: tuple[dict[int, int], dict[int, int]] = ({}, {}),
    view: LiveView | None = None,
) -> str:
    """Simulate with ``config`` (the robot settings and the policy's -p overrides), write the
    outputs and return the summary line."""
    pace = Pace(args.view_rate if view is not None else 0.0)
    found: set[int] = set()
    total = len(scenario.sources)
    bar = ProgressBar(scenario.name, args.max_iters, total, bar=not args.quiet)

    def on_iteration(t: int) -> None:
        bar.update(t + 1, len(found))
        pace()

    recorder, stream = observers(
        run_name(scenario, args.seed), recording, None if view is None else [view.sink]
    )

    def observer(msg: Message) -> None:
        if msg.kind == SOURCES:  # what the robots declared so far
            found.update(i for i in msg.body["ids"] if 0 <= i < total)
        if recorder is not None:
            recorder(msg)

    try:
        result, log = simulate_with_log(
            scenario,
            policy=args.policy,
            settings=config[0],
            params=config[1],
            seed=args.seed,
            max_iters=args.max_iters,
            loss=loss,
            on_iteration=on_iteration,
            kills=failures[0],
            restarts=failures[1],
            recorder=observer,
        )
        bar.update(result["iterations_run"], len(found))
    finally:
        bar.close()
        if stream is not None:  # also on Ctrl-C: the frames still waiting are recorded
            stream.close()
        if recording is not None:
            recording.close()

    written = write_outputs(result, log, scenario, out, figure=not args.no_figure)
    if recording is not None:
        written.append(recording.path)
    return summary(result, scenario, written)


def observers(
    run: str, recording: McapLog | None, sinks: list[Sink] | None = None
) -> tuple[Callable[[Message], None] | None, Stream | None]:
    """What sees every message of an in-process run: the recording's raw channels and the
    viewer's stream (to the recording and to ``sinks``), as dias-recorder over Zenoh."""
    sinks = [*([] if recording is None else [recording_sink(recording)]), *(sinks or [])]
    if not sinks:
        return None, None
    clock = LogClock()
    stream = Stream(run, sinks, clock)
    raw = None if recording is None else mcap_recorder(recording, run, clock)

    def see(msg: Message) -> None:
        if raw is not None:
            raw(msg)
        stream.message(keys.topic(run, msg), msg)

    return see, stream


def summary(result: dict, scenario: Scenario, written: list[Path]) -> str:
    """The one stdout line: what ran, how it went, where it went."""
    n = scenario.n_robots
    head = (
        f"{result['policy']} on {scenario.name} "
        f"({n} robot{'s' if n != 1 else ''}, seed {result['seed']})"
    )
    wrmse = result["wrmse"][-1] if result["wrmse"] else float("nan")
    line = (
        f"{head}: {outcome(result)} (found rule: {result['found_rule']}); "
        f"final WRMSE {wrmse:.4f}; "
        f"median decision {result['decision_ms_median']:.1f} ms/robot-iteration; "
        f"wrote {', '.join(map(str, written))}"
    )
    if result["robots_lost"]:
        lost = ", ".join(
            f"robot {x['robot']} after iteration {x['at']}" for x in result["robots_lost"]
        )
        line += f"; lost {lost}"
    for x in result.get("robots_missing", []):
        at = x["joined_at"]
        came = "never came" if at is None else f"joined after iteration {at}"
        line += f"; robot {x['robot']} missing at the start, {came}"
    for x in result["robots_rejoined"]:
        line += (
            f"; robot {x['robot']} lost after iteration {x['lost_at']}, "
            f"rejoined after iteration {x['at']}"
        )
    never_sought = not any(DECLARING_MODE in modes for modes in result["modes"])
    if not result["all_found"] and result["found_rule"] == "authors" and never_sought:
        line += (
            f"; no robot was ever in mode '{DECLARING_MODE}', and under the found rule "
            "'authors' only such a robot declares sources (docs/plugins.md)"
        )
    return line


def sim_main(argv: list[str] | None = None) -> int:
    """Entry point of ``dias-sim``; returns the exit status instead of exiting."""

    def body(args: argparse.Namespace) -> str:
        scenario = load_scenario(args)
        settings, params = make_settings(args, scenario)
        loss = make_loss(args, scenario.n_robots)
        failures = check_failures(args, scenario.n_robots)
        if settings.sync == "async" and any(failures):
            raise UsageError("--kill and --restart are for lockstep runs (--sync lockstep)")
        out = out_dir(args, scenario)
        recording = None if args.record is None else open_recording(args.record)
        view = None if args.view is None else open_view(args.view, args, PROG)
        try:
            if view is not None:
                wait = "" if args.no_wait else "; waiting for a viewer (--no-wait: start at once)"
                if not args.quiet:
                    print(
                        f"{PROG}: live view at {view.url} (Foxglove: {view.ws_url}){wait}",
                        file=sys.stderr,
                    )
                if not args.no_wait:
                    view.wait_for_viewer()
            return run(args, scenario, (settings, params), out, loss, recording, failures, view)
        except OSError as e:
            raise RunFailed(f"run failed: {e}") from None
        finally:
            if view is not None:
                view.close()
            if recording is not None:  # also when stopped while waiting for a viewer
                recording.close()  # (a second close does nothing)

    bad_input = (ScenarioError, ViewError, PolicyError)
    return run_tool(
        PROG, build_parser(), argv, body, bad_input=bad_input, config=lambda rf, _: rf.for_sim()
    )


if __name__ == "__main__":
    raise SystemExit(sim_main())
