"""--sync async as processes: a robot slowed 3x holds nobody back, where in lockstep every
robot waits for it.  Counts each robot's steps in one run, not seconds."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest
from procs import BIN, ENV, run_file

pytestmark = [pytest.mark.processes]

FINISHED = re.compile(r"dias-agent (\d+): finished after \d+ iterations in [\d.]+ s: (\d+) steps")


def _run(tmp: Path, sync: str, slowed: str) -> tuple[dict, dict[int, int]]:
    """One swarm of paper3 trial 0 at a 0.3 s period, robot 2 slowed 3x: its result and
    each robot's steps."""
    body = f'[algorithm]\npolicy = "dias"\nsync = "{sync}"\nmax_iters = 60\n{slowed}'
    body += "[swarm]\nperiod = 0.3\nstart_timeout = 60\n"
    rf = run_file(tmp, f"slow-{sync}", body)
    if sync == "lockstep":
        rf.write_text(rf.read_text() + '[[robot]]\nid = 2\nargs = ["--period", "0.9"]\n')
    done = subprocess.run(
        [str(BIN / "dias-launch"), str(rf), "--quiet"], env=ENV, capture_output=True,
        text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    out = tmp / "out"
    logs = "".join(p.read_text() for p in (out / "logs").glob("agent-*.log"))
    steps = {int(r): int(s) for r, s in FINISHED.findall(logs)}
    assert sorted(steps) == [0, 1, 2], logs[-2000:]
    return json.loads((out / "result.json").read_text()), steps


def test_an_asynchronous_swarm_goes_on_at_its_own_pace_past_a_slowed_robot(tmp_path) -> None:
    result, steps = _run(tmp_path, "async", '[algorithm.params]\nslowed = "2:3"\n')
    found = [s for s in result["sources"] if s["found_at"] is not None]
    assert steps[2] > 0 and found, (steps, result["sources"])  # a swarm that searches
    # the premise and the point: robot 2 stepped at a third of the rate, the others did not
    # wait (whether every source is found in time depends on the machine's timing; in
    # process, on the seeded schedule, tests/test_agent/test_async.py asks for all)
    assert min(steps[0], steps[1]) >= 2 * steps[2], steps


def test_in_lockstep_every_robot_waits_for_the_slowed_one(tmp_path) -> None:
    result, steps = _run(tmp_path, "lockstep", "")
    # every robot at the slowed one's pace (one may finish an iteration after the others)
    assert result["all_found"] and max(steps.values()) - min(steps.values()) <= 1, steps
