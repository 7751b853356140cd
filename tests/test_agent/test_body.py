"""agent.body: the brain drives a robot only through its body, so another body runs the
same brain and policies; the paper's simulated body is what runs when none is given."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from procs import BIN, ENV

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


class GoalFollower(SimBody):
    """A robot that takes goals, not controls: each step it moves at most 0.02 of the map
    straight to the brain's target, and where there is none it follows the control as the
    simulated robot does."""

    def move(self, u, target) -> bool:
        if target is None:
            return super().move(u, target)
        here = self._state[:2]
        step = self.grid.to_unit(target) - here
        step *= min(1.0, 0.02 / max(float(np.hypot(*step)), 1e-12))
        self._state = np.concatenate([here + step, step])
        return True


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


def test_a_body_that_takes_goals_runs_the_same_brain_and_policy() -> None:
    """The brain and DIAS are unchanged; only how a decision becomes motion differs, so
    the trajectories part from the simulated robot's once DIAS first seeks a target."""
    default = simulate(SCENE)
    follower = simulate(
        SCENE,
        body=lambda i, start, grid, endpoint, settings: GoalFollower(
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
