"""--sync async as processes: a robot slowed 3x holds nobody back, where in lockstep every
robot waits for it (counts each robot's steps in one run, not seconds); and robots that
replay the seeded schedule (no --period) make the in-process run, bit for bit."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest
from procs import BIN, ENV, LOCAL_SH, run_file

from agent.settings import Settings
from dias.sim import simulate
from fieldsim import paper_trial
from swarm.link.loss import LossModel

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


def test_robots_replaying_the_schedule_as_processes_make_the_in_process_run(tmp_path) -> None:
    """paper5 trial 0, robot 1 slowed 2x, a third of the gossip lost: deploy/local.sh
    --sync async without --period against dias-sim --sync async."""
    out = tmp_path / "out"
    args = ["--set", "paper5", "--trial", "0", "--sync", "async", "-p", "slowed=1:2"]
    args += ["--loss", "0.3", "--max-iters", "80", "--out", str(out), "--quiet"]
    done = subprocess.run(
        ["bash", str(LOCAL_SH), *args], env=ENV, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    zenoh = json.loads((out / "result.json").read_text())
    settings = Settings(sync="async", slowed="1:2")
    sim = simulate(paper_trial("paper5", 0), max_iters=80, settings=settings, loss=LossModel(0.3))
    lossless = simulate(paper_trial("paper5", 0), max_iters=80, settings=settings)
    # the premises: robot 1 stepped at about half the others' rate, and the loss mattered
    steps = [len(tr) - 1 for tr in sim["trajectories"]]
    assert steps[1] < 0.6 * min(steps[0], steps[2]), steps
    assert sim["trajectories"] != lossless["trajectories"]
    assert zenoh["iterations"] == sim["iterations"] and zenoh["all_found"], zenoh["sources"]
    for key in ("trajectories", "modes", "targets", "sources", "wrmse"):
        assert zenoh[key] == sim[key], key
