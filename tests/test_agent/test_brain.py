"""agent.brain: how a trial is counted and when a robot may declare a source, against
hand-made trials whose answers follow from the dynamics alone (not from the run's own
record), and what the brain shows its policy: a read-only view, nothing past it."""

from __future__ import annotations

import numpy as np
import pytest

from agent.control.mpc import MpcSettings
from agent.estimate.gp import GaussianProcess
from agent.policies.doss import DossPolicy
from agent.policy import Decision, RobotView
from agent.settings import Settings
from dias.bench.authors import authors_count
from dias.sim import simulate
from fieldsim import Scenario, Source, paper_trial

MAP = ((0.0, 10.0), (0.0, 10.0))
PUSH = np.array([1.0, 0.0])  # full control along +x, in unit-square coordinates


class Push:
    """A scripted robot: constant control ``PUSH``, always in ``mode``."""

    name = "push"
    share_samples = "cell"
    model = GaussianProcess
    mpc = MpcSettings()

    def __init__(self, mode: str = "seeking") -> None:
        self.mode = mode

    def attach(self, view) -> None:
        pass

    def local_coefficients(self, view, t):
        return None

    def decide(self, view, t, averaged):
        return Decision(self.mode, u=PUSH)

    def after_move(self, view, t, decision) -> None:
        pass


def pushed_positions(start: tuple[float, float], n: int) -> list[np.ndarray]:
    """Position after each of n steps, from the Euler recurrence written out (dt 0.1, gain 0.8,
    the map's 10 m scale): p' = p + 0.08 v, v' = v + 0.1 u."""
    p, v, out = np.array(start) / 10.0, np.zeros(2), []
    for _ in range(n):
        p, v = p + 0.1 * 0.8 * v, v + 0.1 * PUSH
        out.append(p * 10.0)
    return out


def one_robot(sources: list[tuple[float, float]], start=(1.0, 5.0)) -> Scenario:
    return Scenario(
        map=MAP,
        noise_std=0.001,
        found_radius=0.4,
        sources=tuple(Source(s, 0.8, 1.0) for s in sources),
        robot_starts=(start,),
        name="hand-made",
    )


@pytest.mark.parametrize("k", [3, 9])
def test_the_last_find_at_a_known_iteration_is_the_count(k: int) -> None:
    """A source placed where the scripted robot ends step k is found by the detect that
    follows the k-th move: k iterations, and the authors' count is k + 1."""
    path = pushed_positions((1.0, 5.0), 12)
    first = path[0] - np.array([0.3, 0.0])  # behind the start: within d of step 1 only
    last = path[k - 1] + np.array([0.0, 0.39])  # within d of step k, beyond d of step k - 1
    assert np.hypot(*(path[0] - first)) <= 0.4 < np.hypot(*(path[k - 1] - first))
    assert np.hypot(*(path[k - 2] - last)) > 0.4
    r = simulate(one_robot([first, last]), policy=lambda: Push(), max_iters=40)
    assert [s["found_at"] for s in r["sources"]] == [1, k]
    assert r["all_found"] and r["iterations"] == k and r["iterations_run"] == k
    assert authors_count(r) == k + 1
    np.testing.assert_allclose(r["trajectories"][0][1 : k + 1], path[:k], atol=1e-9)


@pytest.mark.parametrize(("rule", "found_at"), [("authors", None), ("paper", 1)])
def test_a_robot_not_seeking_declares_nothing_under_the_authors_rule(rule, found_at) -> None:
    """The robot passes over a source while sensing: only the paper's rule declares it."""
    path = pushed_positions((1.0, 5.0), 6)
    r = simulate(
        one_robot([path[0]]),
        policy=lambda: Push("sensing"),
        max_iters=6,
        settings=Settings(found_rule=rule),
    )
    assert set(r["modes"][0]) == {"sensing"}
    assert r["sources"][0]["found_at"] == found_at


class _Snoop:
    """A policy that records what it was handed and tries to reach past its view."""

    name = "snoop"
    share_samples = "cell"
    model = DossPolicy.model
    mpc = DossPolicy().mpc

    def __init__(self) -> None:
        self.seen: list[str] = []

    def attach(self, view) -> None:
        self.seen.append(type(view).__name__)

    def local_coefficients(self, view, t):
        return None

    def decide(self, view, t, averaged):
        public = {n for n in dir(view) if not n.startswith("_")}
        promised = {n for n in dir(RobotView) if not n.startswith("_")}
        self.seen.extend(sorted(public ^ promised))  # exactly the protocol's names, no more
        for array in (view.mean, view.std, view.cell):
            with pytest.raises(ValueError, match="read-only"):
                array[0] = 1
        with pytest.raises(TypeError):
            view.known[99] = (0.0, 0.0)  # type: ignore[index]
        return Decision("seeking", target=None)

    def after_move(self, view, t, decision) -> None:
        pass


def test_a_policy_sees_a_read_only_view_not_the_brain() -> None:
    snoops: list[_Snoop] = []
    r = simulate(
        paper_trial("paper3", 0), policy=lambda: snoops.append(_Snoop()) or snoops[-1], max_iters=3
    )
    assert r["iterations_run"] == 3
    for s in snoops:
        assert s.seen == ["BrainView"], s.seen  # the view was all it got, and nothing past it
    # with no target the brain holds the robot where it is (MPC to its own position)
    for traj in r["trajectories"]:
        assert np.hypot(*(np.array(traj[-1]) - np.array(traj[0]))) < 1e-9
