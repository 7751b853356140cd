"""``dias-report``: score a recorded run (MCAP) and draw its figure, like ``dias-sim`` does.

A recording of ``dias-recorder`` (over Zenoh) or ``dias-sim --record`` holds every message
of the run, including the ``run`` events: the scenario and seed from the field
(fieldsim.service.scenario_event) and each robot's inputs (agent.runinfo.start_event).
That is all the report needs.  It decodes every message through the same codec and
validation as a receiver, skips (and counts) what fails, and builds result.json with
dias.result, so it equals what the live run wrote.

Exit status: 0 when a report was written, 2 for bad input (a missing or unreadable file, not
MCAP, or a recording without the run events); every error is one line on stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agent.estimate.grid import Grid
from agent.runinfo import RunInputs, agreed_inputs, missing_of
from agent.schedule import parse_slowed, ticks_per_iteration
from agent.settings import Settings
from dias.cli import summary
from dias.mcaplog import MSGPACK, McapError, stream_mcap
from dias.metrics import RunLog
from dias.result import assemble_result, write_outputs
from dias.sim import effective_scenario
from fieldsim.scenario import Scenario, ScenarioError
from swarm.cliutil import OneLineParser, add_config_argument, make_out_dir, run_tool
from swarm.wire import keys
from swarm.wire.codec import decode
from swarm.wire.messages import (
    ESTIMATE,
    FIELD,
    RUN,
    InvalidMessage,
    Message,
    run_event_info,
    unpack_array,
    unpack_mask,
    validate,
)

PROG = "dias-report"


class ReportError(Exception):
    """Bad input; the message is the one line we print."""


class IncompleteRecording(RuntimeError):
    """A robot known to have finished left no finish event: the recorder missed the end."""


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description="Score a recorded run (an MCAP file of dias-recorder or dias-sim --record): "
        "writes result.json (the same schema as dias-sim) and run.png, and prints a one-line "
        "summary.",
    )
    p.add_argument("recording", type=Path, metavar="FILE.mcap", help="the recording")
    add_config_argument(p, "the recording (OUT/run.mcap) and the output folder (OUT)")
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="directory for result.json and run.png (default: the recording's folder)",
    )
    p.add_argument(
        "--finished",
        type=_ids,
        default=frozenset(),
        metavar="IDS",
        help="robots known to have finished (e.g. 0,2; deploy/local.sh passes them): if one "
        "has no finish event in the recording, the recording is incomplete (exit 1)",
    )
    p.add_argument("--no-figure", action="store_true", help="do not draw run.png")
    p.add_argument("--quiet", action="store_true", help="no notes on stderr")
    return p


@dataclass
class Recording:
    """A decoded recording: the run's inputs, its valid messages and what was skipped."""

    scenario: Scenario
    inputs: RunInputs  # the robots' start inputs, with the field's seed
    messages: list[Message]
    kinds: Counter[str]
    skipped: Counter[str]  # reason -> messages not scored
    finished: frozenset[int]  # robots whose finish event was scored
    wall_s: float | None
    missing: frozenset[int] = frozenset()  # robots the swarm started without
    notes: list[str] = field(default_factory=list)


def load_recording(path: Path) -> Recording:
    """Read and decode ``path``; ReportError when it cannot be scored.

    A recording may be hostile, so a message is scored only if a receiver of the run would
    have believed it: it decodes and validates, its topic is where its sender publishes it
    in this run (the run of the field's scenario event), it is the first for its (kind, t,
    r, sender, recipient), it comes before its sender's finish event and no later than the
    run's last iteration.  Everything else is skipped and counted, so time and memory stay
    proportional to the file, whatever its iterations say.
    """
    notes: list[str] = []
    skipped: Counter[str] = Counter()
    run: str | None = None
    scenario_ev: tuple[Scenario, int] | None = None
    starts: dict[int, RunInputs] = {}
    missing: dict[int, list[int]] = {}  # robot -> those it went on without
    # two passes over the file, one message at a time: first the run's bookkeeping, then
    # the messages, so memory stays bounded by what is believed (a 1.68 GB flood of
    # duplicates once took 1.78 GB)
    for topic, msg, _ in _decoded(path, lambda _: None, Counter()):
        if msg.kind != RUN:
            continue
        try:
            info = run_event_info(msg)
            event = msg.body["event"]
            if event == "scenario" and msg.sender == FIELD and scenario_ev is None:
                scenario_ev = _scenario(info)
                run = _run_of(topic, msg)
            elif (
                event == "start"
                and msg.sender != FIELD
                and run is not None
                and keys.check_topic(run, topic, msg)
            ):
                inputs = starts.setdefault(msg.sender, RunInputs.from_dict(info))
                missing.setdefault(msg.sender, missing_of(info, inputs.n_robots))
        except (InvalidMessage, ScenarioError, KeyError, TypeError, ValueError):
            skipped["invalid"] += 1
    if scenario_ev is None or run is None:
        raise ReportError(f"{path}: no scenario event in the recording (is the field recorded?)")
    if not starts:
        raise ReportError(f"{path}: no robot start event in the recording")
    scenario, seed = scenario_ev
    start = agreed_inputs(starts)
    if any(s != start for s in starts.values()):
        odd = sorted(r for r, s in starts.items() if s != start)
        notes.append(f"robots disagree on their start inputs; using the majority's, not {odd}")
    n = start.n_robots
    if scenario.n_robots < n:
        raise ReportError(
            f"{path}: the scenario has {scenario.n_robots} robot starts, the robots say {n}"
        )
    settings = start.settings
    scenario = effective_scenario(scenario.with_robots(n), settings)

    grid_n = Grid(scenario.map, settings.grid_size).n
    ticks = ticks_per_iteration(settings.sync)
    messages: list[Message] = []
    kinds: Counter[str] = Counter()
    seen: set[tuple] = set()
    finished: set[int] = set()
    times = [math.inf, -math.inf]  # the first and last log time
    for topic, msg, log_time in _decoded(path, notes.append, skipped):
        kinds[msg.kind] += 1
        times = [min(times[0], log_time), max(times[1], log_time)]
        why = _skip_reason(msg, topic, run, start.max_iters * ticks, seen, finished)
        if why is None:
            try:  # what a receiver of this run would accept, and an estimate RunLog can use
                m = validate(msg, bounds=scenario.map, n_robots=n)
                if m.kind == ESTIMATE:
                    cell = unpack_mask(m.body["cell"], grid_n)
                    unpack_array(m.body["mean"], int(cell.sum()))
            except InvalidMessage:
                why = "invalid"
        if why is not None:
            skipped[why] += 1
            continue
        if msg.kind == RUN and msg.body["event"] == "finish":
            finished.add(msg.sender)
        messages.append(m)
    messages, cut = _contiguous(messages, ticks, 1 if ticks == 1 else _async_gap(settings))
    skipped["after the last iteration"] += cut
    wall_s = (times[1] - times[0]) / 1e9 if kinds else None
    if seed != start.seed:
        notes.append(f"the field's seed is {seed}, the robots' {start.seed}; using the field's")
    return Recording(
        missing=_went_without(missing, starts, start),
        scenario=scenario,
        inputs=dataclasses.replace(start, seed=seed),
        messages=messages,
        kinds=kinds,
        skipped=+skipped,
        finished=frozenset(finished),
        wall_s=wall_s,
        notes=notes,
    )


def _went_without(
    missing: dict[int, list[int]], starts: dict[int, RunInputs], agreed: RunInputs
) -> frozenset[int]:
    """The robots the swarm started without: named missing by more than half of the robots
    that started with the agreed inputs (one robot's word cannot make another missing)."""
    voters = [r for r in starts if starts[r] == agreed]
    votes = Counter(m for r in voters for m in missing.get(r, []))
    return frozenset(r for r, k in votes.items() if 2 * k > len(voters))


def _decoded(
    path: Path, on_truncated: Callable[[str], None] | None, skipped: Counter[str]
) -> Iterator[tuple[str, Message, int]]:
    """The recording's messages in our encoding, decoded one at a time (topic, message, log
    time); what does not decode is counted in ``skipped``.  ReportError if it is unreadable."""
    try:
        for topic, data, log_time, encoding in stream_mcap(path, on_truncated=on_truncated):
            if encoding != MSGPACK:  # liveliness events (json) and anything foreign
                continue
            try:
                yield topic, decode(data), log_time
            except InvalidMessage:
                skipped["invalid"] += 1
    except McapError as e:
        raise ReportError(str(e)) from None


def _run_of(topic: str, msg: Message) -> str:
    """The run a scenario event names by its topic (``dias/<run>/field/run``)."""
    parts = topic.split("/")
    if len(parts) != 4 or parts[0] != keys.ROOT:
        raise InvalidMessage("scenario event: not on a run's topic")
    run = keys.check_run_name(parts[1])
    if not keys.check_topic(run, topic, msg):
        raise InvalidMessage("scenario event: not on the field's topic")
    return run


def _skip_reason(
    msg: Message, topic: str, run: str, max_iters: int, seen: set[tuple], finished: set[int]
) -> str | None:
    """Why a receiver of ``run`` would not have believed ``msg``, or None."""
    if not keys.check_topic(run, topic, msg):
        return "forged"
    if msg.sender in finished:
        return "after its sender finished"
    if msg.t > max_iters:
        return "after the last iteration"
    ident = (msg.kind, msg.t, msg.r, msg.sender, msg.to)
    if ident in seen and msg.kind != RUN:  # the field repeats its scenario for late joiners
        return "duplicate"
    seen.add(ident)
    return None


def _contiguous(messages: list[Message], ticks: int = 1, gap: int = 1) -> tuple[list[Message], int]:
    """Only the iterations 0..T-1 that the robots went through, T being the first iteration
    that begins ``gap`` iterations without anybody's estimate (so a stray far-future message
    cannot stretch the run); returns the kept messages and how many were cut.  ``ticks``:
    message times per iteration (agent.schedule.ticks_per_iteration); ``gap``: 1 in lockstep,
    where every robot publishes one each iteration, and in an asynchronous run the slowest
    robot's period in iterations and one more (:func:`_async_gap`), as the robots finish
    at their own times and the last one may be the slowest."""
    with_estimate = {m.t // ticks for m in messages if m.kind == ESTIMATE}
    last = 0
    while any(last + k in with_estimate for k in range(gap)):
        last += 1
    kept = [m for m in messages if m.kind == RUN or m.t < last * ticks]
    return kept, len(messages) - len(kept)


def _async_gap(settings: Settings) -> int:
    """The most iterations between two steps of an asynchronous run's slowest robot, and
    one more (agent.schedule: its period is its slow-down times 1 +- period_spread)."""
    slowest = max(parse_slowed(settings.slowed).values(), default=1.0)
    return math.ceil(slowest * (1 + settings.period_spread)) + 1


def _scenario(info: dict[str, Any]) -> tuple[Scenario, int]:
    seed = info["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError("scenario event: bad seed")
    return Scenario.from_dict(info["scenario"], "scenario event"), seed


def score(rec: Recording) -> tuple[dict[str, Any], RunLog]:
    """The result object of the recorded run (dias.result) and the filled RunLog."""
    grid = Grid(rec.scenario.map, rec.inputs.settings.grid_size)
    measured = rec.inputs.settings.confirm == "measured"
    ticks = ticks_per_iteration(rec.inputs.settings.sync)
    log = RunLog(rec.inputs.n_robots, grid, rec.scenario, by_position=measured, ticks=ticks)
    log.missing = set(rec.missing)
    for msg in rec.messages:
        log(msg)
    result = assemble_result(log, rec.scenario, rec.inputs)
    if rec.wall_s is not None:
        result["timing"]["wall_s"] = rec.wall_s  # first to last message, from log times
    return result, log


def _ids(text: str) -> frozenset[int]:
    """``"0,2"`` -> {0, 2}; argparse turns a ValueError into a one-line error."""
    ids = [int(x) for x in text.split(",") if x.strip()]
    if any(not 0 <= i < 10_000 for i in ids):
        raise ValueError(text)
    return frozenset(ids)


def report(args: argparse.Namespace) -> str:
    """Read, score, write; returns the summary line."""
    rec = load_recording(args.recording)
    missing = sorted(args.finished - rec.finished)
    if missing:
        raise IncompleteRecording(
            f"recording incomplete: robot{'s' if len(missing) > 1 else ''} "
            f"{', '.join(map(str, missing))} finished, but {args.recording} has no finish "
            "event of it (did the recorder die?)"
        )
    out = make_out_dir(args.out if args.out is not None else args.recording.parent)
    if not args.quiet:
        for note in rec.notes:
            print(f"{PROG}: note: {note}", file=sys.stderr)
    result, log = score(rec)
    try:
        written = write_outputs(result, log, rec.scenario, out, figure=not args.no_figure)
    except OSError as e:
        raise ReportError(f"--out {out}: cannot write ({e.strerror or e})") from None
    line = summary(result, rec.scenario, written)
    if rec.skipped:
        total = sum(rec.skipped.values())
        why = ", ".join(f"{k} {v}" for k, v in sorted(rec.skipped.items()))
        line += f"; skipped {total} message{'s' if total != 1 else ''} ({why})"
    return line


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``dias-report``; returns the exit status."""
    return run_tool(
        PROG,
        build_parser(),
        argv,
        report,
        bad_input=(ReportError,),
        failures=(IncompleteRecording,),
        config=lambda rf, _: rf.for_report(),
    )


if __name__ == "__main__":
    raise SystemExit(main())
