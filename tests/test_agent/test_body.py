"""agent.body: the brain drives a robot only through its body, so another body runs the
same brain and policies; the paper's simulated body is what runs when none is given."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import pytest
from paths import EXAMPLES
from procs import BIN, ENV, LOCAL_SH

from agent import bodies
from agent.bodies.sim import SimBody
from dias.sim import simulate
from fieldsim import paper_trial

SCENE = paper_trial("paper3", 0)


class SlowToConfirm(SimBody):
    """The simulated robot, whose confirmations go unanswered every other time (a sensor
    or a field that did not answer in time)."""

    calls = 0

    async def confirm(self, t, ids, positions):
        type(self).calls += 1
        if type(self).calls % 2:
            return None
        return await super().confirm(t, ids, positions)


def test_no_body_given_is_the_simulated_robot_bit_for_bit() -> None:
    made = simulate(SCENE, body=lambda i, start, grid, endpoint, settings: SimBody(
        i, start, grid, endpoint, settings.timeout
    ))  # fmt: skip
    default = simulate(SCENE)
    for key in ("iterations", "trajectories", "modes", "targets", "sources", "wrmse"):
        assert made[key] == default[key], key


def test_an_unanswered_confirmation_is_asked_again_and_the_run_goes_on() -> None:
    """A peer's declaration counts once the body backs it; when the body cannot tell, the
    brain asks again next iteration (it once read the missing answer and crashed)."""
    result = simulate(
        SCENE,
        body=lambda i, start, grid, endpoint, settings: SlowToConfirm(
            i, start, grid, endpoint, settings.timeout
        ),
    )
    assert SlowToConfirm.calls >= 2  # the premise: some confirmations went unanswered
    assert result["all_found"], result["sources"]


@pytest.fixture
def goal_body(monkeypatch):
    """tests/examples/goal_body.py's robot, importable as a plug-in would be."""
    monkeypatch.syspath_prepend(str(EXAMPLES))
    sys.modules.pop("goal_body", None)
    from goal_body import GoalFollower

    return GoalFollower


def test_a_body_that_takes_goals_runs_the_same_brain_and_policy(goal_body) -> None:
    """The brain and DIAS are unchanged; only how a decision becomes motion differs, so
    the trajectories part from the simulated robot's once DIAS first seeks a target."""
    default = simulate(SCENE)
    follower = simulate(
        SCENE,
        body=lambda i, start, grid, endpoint, settings: goal_body(
            i, start, grid, endpoint, settings.timeout
        ),
    )
    # the first iteration a target drives a robot (trajectories start with the start)
    first = min(m.index("seeking") for m in default["modes"] if "seeking" in m)
    assert follower["trajectories"] != default["trajectories"]
    for mine, theirs in zip(follower["trajectories"], default["trajectories"], strict=True):
        assert mine[: first + 1] == theirs[: first + 1]
    assert follower["all_found"], follower["sources"]


@pytest.mark.processes
def test_a_body_is_chosen_by_name_and_a_bad_one_is_a_line() -> None:
    assert bodies.load("sim").__name__ == "agent.bodies.sim"
    with pytest.raises(bodies.BodyNotFound, match="no body 'nope'"):
        bodies.load("nope")
    for name, says in (("json", "not a body backend"), ("nope", "no body 'nope'")):
        proc = subprocess.run(
            [str(BIN / "dias-agent"), "--body", name, "--id", "0"],
            capture_output=True, text=True, timeout=120, env=ENV,
        )  # fmt: skip
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
        assert says in proc.stderr


@pytest.mark.processes
def test_local_sh_drives_a_body_from_a_file_as_the_in_process_swarm_does(
    goal_body, tmp_path
) -> None:
    """deploy/local.sh --body goal_body: three dias-agent processes drive the goal-taking
    body from tests/examples/, and the run is the in-process one, bit for bit."""
    env = {**ENV, "PYTHONPATH": os.pathsep.join([str(EXAMPLES), ENV.get("PYTHONPATH", "")])}
    out = tmp_path / "goal"
    argv = ["--set", "paper3", "--trial", "0", "--body", "goal_body", "--out", str(out)]
    proc = subprocess.run(
        ["bash", str(LOCAL_SH), *argv, "--quiet", "--no-figure"],
        capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    zenoh = json.loads((out / "result.json").read_text())
    sim = simulate(
        SCENE,
        body=lambda i, start, grid, endpoint, settings: goal_body(
            i, start, grid, endpoint, settings.timeout
        ),
    )
    assert zenoh["trajectories"] != simulate(SCENE)["trajectories"]  # the premise: its body
    for key in ("iterations", "trajectories", "modes", "targets", "sources", "wrmse"):
        assert zenoh[key] == sim[key], key


class BrokenSensor(SimBody):
    """The simulated robot, whose sensor reads 1e308 or NaN every third iteration."""

    async def sense(self, t):
        value = await super().sense(t)
        return (1e308, math.nan, value)[t % 3]


def test_a_broken_sensors_readings_are_not_taken_and_the_run_goes_on() -> None:
    result = simulate(
        SCENE,
        body=lambda i, start, grid, endpoint, settings: BrokenSensor(
            i, start, grid, endpoint, settings.timeout
        ),
    )
    # the premise: the absurd readings were there, and each was counted, not taken
    dropped = [result["traffic"][str(r)].get("implausible", 0) for r in range(3)]
    assert all(n >= result["iterations_run"] // 3 for n in dropped), dropped
    assert result["all_found"], result["sources"]
    assert all(math.isfinite(w) for w in result["wrmse"])
