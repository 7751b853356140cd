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
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agent.estimate.grid import Grid
from agent.runinfo import RunInputs
from dias.cli import summary
from dias.metrics import RunLog
from dias.result import assemble_result, write_outputs
from dias.sim import effective_scenario
from fieldsim.scenario import Scenario, ScenarioError
from swarm.cliutil import OneLineParser, make_out_dir, run_tool
from swarm.codec import decode
from swarm.mcaplog import MSGPACK, McapError, read_mcap
from swarm.messages import (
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


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description="Score a recorded run (an MCAP file of dias-recorder or dias-sim --record): "
        "writes result.json (the same schema as dias-sim) and run.png, and prints a one-line "
        "summary.",
    )
    p.add_argument("recording", type=Path, metavar="FILE.mcap", help="the recording")
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="directory for result.json and run.png (default: the recording's folder)",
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
    invalid: int
    wall_s: float | None
    notes: list[str] = field(default_factory=list)


def load_recording(path: Path) -> Recording:
    """Read and decode ``path``; ReportError when it cannot be scored."""
    notes: list[str] = []
    try:
        records = list(read_mcap(path, on_truncated=notes.append))
    except McapError as e:
        raise ReportError(str(e)) from None
    decoded: list[tuple[Message, int]] = []
    invalid = 0
    for _topic, data, log_time, encoding in records:
        if encoding != MSGPACK:  # liveliness events (json) and anything foreign
            continue
        try:
            decoded.append((decode(data), log_time))
        except InvalidMessage:
            invalid += 1

    scenario_ev: tuple[Scenario, int] | None = None
    starts: dict[int, RunInputs] = {}
    for msg, _ in decoded:
        if msg.kind != RUN:
            continue
        try:
            info = run_event_info(msg)
            event = msg.body["event"]
            if event == "scenario" and msg.sender == FIELD and scenario_ev is None:
                scenario_ev = _scenario(info)
            elif event == "start" and msg.sender != FIELD:
                starts.setdefault(msg.sender, RunInputs.from_dict(info))
        except (InvalidMessage, ScenarioError, KeyError, TypeError, ValueError):
            invalid += 1
    if scenario_ev is None:
        raise ReportError(f"{path}: no scenario event in the recording (is the field recorded?)")
    if not starts:
        raise ReportError(f"{path}: no robot start event in the recording")
    scenario, seed = scenario_ev
    start = starts[min(starts)]
    if any(s != start for s in starts.values()):
        notes.append("robots disagree on their start inputs; using robot " + str(min(starts)))
    n = start.n_robots
    if scenario.n_robots < n:
        raise ReportError(
            f"{path}: the scenario has {scenario.n_robots} robot starts, the robots say {n}"
        )
    settings = start.settings
    scenario = effective_scenario(scenario.with_robots(n), settings)

    grid_n = Grid(scenario.map, settings.grid_size).n
    messages: list[Message] = []
    kinds: Counter[str] = Counter()
    times: list[int] = []
    for msg, log_time in decoded:
        kinds[msg.kind] += 1
        times.append(log_time)
        try:  # what a receiver of this run would accept, and an estimate RunLog can use
            m = validate(msg, bounds=scenario.map, n_robots=n)
            if m.kind == ESTIMATE:
                cell = unpack_mask(m.body["cell"], grid_n)
                unpack_array(m.body["mean"], int(cell.sum()))
        except InvalidMessage:
            invalid += 1
            continue
        messages.append(m)
    wall_s = (max(times) - min(times)) / 1e9 if times else None
    if seed != start.seed:
        notes.append(f"the field's seed is {seed}, the robots' {start.seed}; using the field's")
    return Recording(
        scenario=scenario,
        inputs=dataclasses.replace(start, seed=seed),
        messages=messages,
        kinds=kinds,
        invalid=invalid,
        wall_s=wall_s,
        notes=notes,
    )


def _scenario(info: dict[str, Any]) -> tuple[Scenario, int]:
    seed = info["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError("scenario event: bad seed")
    return Scenario.from_dict(info["scenario"], "scenario event"), seed


def score(rec: Recording) -> tuple[dict[str, Any], RunLog]:
    """The result object of the recorded run (dias.result) and the filled RunLog."""
    log = RunLog(rec.inputs.n_robots, Grid(rec.scenario.map, rec.inputs.settings.grid_size))
    for msg in rec.messages:
        log(msg)
    result = assemble_result(log, rec.scenario, rec.inputs)
    if rec.wall_s is not None:
        result["timing"]["wall_s"] = rec.wall_s  # first to last message, from log times
    return result, log


def report(args: argparse.Namespace) -> str:
    """Read, score, write; returns the summary line."""
    rec = load_recording(args.recording)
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
    if rec.invalid:
        line += f"; skipped {rec.invalid} invalid message{'s' if rec.invalid != 1 else ''}"
    return line


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``dias-report``; returns the exit status."""
    return run_tool(PROG, build_parser(), argv, report, bad_input=(ReportError,))


if __name__ == "__main__":
    raise SystemExit(main())
