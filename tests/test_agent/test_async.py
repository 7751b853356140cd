"""--sync async: the seeded schedule, push-sum gossip against the plain mean, and an
asynchronous swarm in process that is a pure function of its inputs."""

from __future__ import annotations

import numpy as np
import pytest

from agent.pushsum import PushSum, plausible_share
from agent.schedule import TICKS, Schedule, parse_slowed
from agent.settings import Settings
from dias.sim import simulate
from fieldsim.paper import paper_trial


def test_the_schedule_is_the_seeds_and_slows_whom_it_is_told() -> None:
    a = Schedule.seeded(5, 7, {2: 3.0})
    assert a == Schedule.seeded(5, 7, {2: 3.0}) and a != Schedule.seeded(5, 8, {2: 3.0})
    assert all(0.9 * TICKS <= p <= 1.1 * TICKS for i, p in enumerate(a.periods) if i != 2)
    assert 2.7 * TICKS <= a.periods[2] <= 3.3 * TICKS
    assert all(0 <= ph < p for ph, p in zip(a.phases, a.periods, strict=True))
    events = list(a.events(200, rounds=5))
    assert events == sorted(events)
    steps = [i for _, i, step in events if step]
    assert steps.count(2) < steps.count(0) / 2
    gossip = [t for t, i, step in events if i == 0 and not step and t < a.phases[0] + a.periods[0]]
    assert len(gossip) == 4  # t_c = 5 exchanges a period: the step's and 4 between
    lat = {a.latency(0, 1, t) for t in range(500)}
    assert lat == set(range(1, TICKS // 2 + 1))  # never the same tick, at most half a period
    assert not a.heard(0, 1, 10, 10) and a.heard(0, 1, 10, 10 + TICKS // 2)


@pytest.mark.parametrize("text", ["2", "2:0.5", "x:3", "2:3,2:4", "-1:2", "2:nan", "2:1e9"])
def test_a_bad_slowdown_is_one_line(text: str) -> None:
    with pytest.raises(ValueError, match="ROBOT:FACTOR"):
        parse_slowed(text)
    assert parse_slowed(" 2:3, 4:1.5 ") == {2: 3.0, 4: 1.5} and parse_slowed("") == {}


def _gossip(locals_: list[np.ndarray], steps: int, seed: int, loss: float) -> list[PushSum]:
    """Robots on a ring stepping in random order; each share arrives 1-4 ticks later, or
    never (``loss``); what each robot took from each peer is its own business."""
    rng = np.random.default_rng(seed)
    n = len(locals_)
    robots = [PushSum(keep=10**9) for _ in range(n)]
    flight: list[tuple[int, int, int, int, np.ndarray]] = []  # (arrives, to, from, t, sum)
    for t in range(steps):
        i = int(rng.integers(n))
        for m in [m for m in flight if m[0] <= t and m[1] == i]:
            delta = robots[i].take(m[2], m[3], m[4])
            if delta is not None:
                robots[i].add(delta)
        flight = [m for m in flight if not (m[0] <= t and m[1] == i)]
        _, sums = robots[i].step(locals_[i], [(i - 1) % n, (i + 1) % n], t)
        for j, running in sums.items():
            if rng.uniform() >= loss:
                flight.append((t + int(rng.integers(1, 5)), j, i, t, running.copy()))
    return robots


@pytest.mark.parametrize("loss", [0.0, 0.3])
def test_push_sum_reaches_the_plain_mean_in_any_order_and_under_loss(loss: float) -> None:
    """Against numpy's mean of the local values: running sums lose no mass to a lost or
    overtaken message, so every ratio tends to the mean (plain averaging of the latest
    values would not)."""
    rng = np.random.default_rng(1)
    locals_ = [rng.normal(size=4) * 10 for _ in range(6)]
    robots = _gossip(locals_, 3000, seed=2, loss=loss)
    mean = np.mean(locals_, axis=0)
    for r in robots:
        assert r.mass is not None
        np.testing.assert_allclose(r.mass[:-1] / r.mass[-1], mean, rtol=1e-6, atol=1e-6)


def test_a_share_a_working_robot_could_not_send_is_implausible() -> None:
    bounds = np.array([1.0, 1.0])
    assert plausible_share(np.array([0.5, -0.5, 0.3]), bounds, 3)
    assert plausible_share(np.array([2.0, 0.0, 0.3]), bounds, 3)  # small weight, whole change
    for bad in ([0.1, 0.1, 0.0], [0.1, 0.1, 4.0], [4.0, 0.0, 1.0], [np.nan, 0.0, 1.0]):
        assert not plausible_share(np.array(bad), bounds, 3)


def test_an_asynchronous_swarm_in_process_is_a_pure_function_of_its_inputs() -> None:
    """Two runs of the same inputs agree bit for bit; a slowed robot takes fewer steps; the
    swarm finds every source."""
    settings = Settings(sync="async", slowed="2:3")
    runs = [
        simulate(paper_trial("paper3", 0), policy="dias", max_iters=200, seed=0, settings=settings)
        for _ in range(2)
    ]
    keys = ("iterations", "trajectories", "sources", "wrmse", "targets")
    assert all(runs[0][k] == runs[1][k] for k in keys)
    steps = [len(tr) for tr in runs[0]["trajectories"]]
    assert steps[2] < 0.5 * min(steps[:2])  # premise: robot 2 ran at a third of the rate
    assert runs[0]["all_found"], runs[0]["iterations"]
    gossip = runs[0]["traffic"]["0"]
    assert gossip["published"] > 0 and gossip["implausible"] == 0
    other = simulate(
        paper_trial("paper3", 0), policy="dias", max_iters=200, seed=1, settings=settings
    )
    assert other["trajectories"] != runs[0]["trajectories"]  # the seed is the schedule's too
