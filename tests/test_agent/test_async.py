"""--sync async: the seeded schedule, push-sum gossip against the plain mean, and an
asynchronous swarm in process that is a pure function of its inputs."""

from __future__ import annotations

import numpy as np
import pytest

from agent.async_brain import AsyncBrain
from agent.pushsum import PushSum, plausible_share
from agent.schedule import TICKS, Schedule, parse_slowed
from agent.settings import Settings
from dias.sim import simulate, simulate_with_log
from fieldsim.paper import paper_trial
from swarm.wire.messages import Message, pack_array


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


def _gossip(
    locals_: list[np.ndarray], steps: int, seed: int, loss: float
) -> tuple[list[PushSum], int]:
    """Robots on a ring stepping in random order; each share arrives 1-4 ticks later, or
    never (``loss``); the robots, and how many shares were lost."""
    rng = np.random.default_rng(seed)
    n = len(locals_)
    robots = [PushSum(keep=10**9) for _ in range(n)]
    lost = 0
    flight: list[tuple[int, int, int, int, np.ndarray]] = []  # (arrives, to, from, t, sum)
    for t in range(steps):
        i = int(rng.integers(n))
        for m in [m for m in flight if m[0] <= t and m[1] == i]:
            delta = robots[i].take(m[2], m[3], m[4])
            if delta is not None:
                robots[i].add(m[2], t, delta)
        flight = [m for m in flight if not (m[0] <= t and m[1] == i)]
        _, sums = robots[i].step(locals_[i], [(i - 1) % n, (i + 1) % n], t)
        for j, running in sums.items():
            if rng.uniform() >= loss:
                flight.append((t + int(rng.integers(1, 5)), j, i, t, running.copy()))
            else:
                lost += 1
    return robots, lost


@pytest.mark.parametrize("loss", [0.0, 0.3])
def test_push_sum_reaches_the_plain_mean_in_any_order_and_under_loss(loss: float) -> None:
    """Against numpy's mean of the local values: running sums lose no mass to a lost or
    overtaken message, so every ratio tends to the mean (plain averaging of the latest
    values would not)."""
    rng = np.random.default_rng(1)
    locals_ = [rng.normal(size=4) * 10 for _ in range(6)]
    robots, lost = _gossip(locals_, 3000, seed=2, loss=loss)
    assert (lost > 500) == (loss > 0)  # the premise: shares were lost when they should be
    mean = np.mean(locals_, axis=0)
    for r in robots:
        assert r.mass is not None
        np.testing.assert_allclose(r.mass[:-1] / r.mass[-1], mean, rtol=1e-6, atol=1e-6)


def test_robots_that_meet_mid_run_share_and_a_taker_is_cut_off_after_its_trial() -> None:
    """Two robots that become neighbours long after the run's start exchange mass and reach
    their mean; a third that only takes is given mass for ``keep`` ticks after each time
    it comes into range, and none otherwise."""
    keep = 20
    a, b = PushSum(keep), PushSum(keep)
    for t in range(100):  # alone, each on its own
        a.step(np.array([1.0]), [], t)
        b.step(np.array([3.0]), [], t)
    for t in range(100, 400):
        _, to_b = a.step(np.array([1.0]), [1], t)
        _, to_a = b.step(np.array([3.0]), [0], t)
        for robot, sums, peer in ((b, to_b, 0), (a, to_a, 1)):
            if (running := sums.get(1 - peer)) is not None:
                delta = robot.take(peer, t, running)
                if delta is not None and delta.any():
                    robot.add(peer, t, delta)
    for r in (a, b):
        assert r.mass is not None
        assert r.mass[0] / r.mass[1] == pytest.approx(2.0, rel=1e-6)

    c = PushSum(keep)
    shared, last = [], 0.0
    for t in range(300):
        near = 50 <= t < 150 or 200 <= t < 300  # the taker (robot 9) in range twice
        _, sums = c.step(np.array([1.0]), [9] if near else [], t)
        if 9 in sums and sums[9][-1] > last:  # its running sum grew: c gave it a share
            shared.append(t)
            last = sums[9][-1]
    assert shared == list(range(50, 50 + keep + 1)) + list(range(200, 200 + keep + 1))


def test_a_share_a_working_robot_could_not_send_is_implausible() -> None:
    bounds = np.array([1.0, 1.0])
    running = np.array([3.0, -2.0, 5.0])  # all it sent so far: a mix of estimates
    assert plausible_share(np.array([0.5, -0.5, 0.3]), running, bounds, 3)
    assert plausible_share(np.array([2.0, 0.0, 0.3]), running, bounds, 3)  # small weight
    for bad in ([0.1, 0.1, 0.0], [0.1, 0.1, 4.0], [4.0, 0.0, 1.0], [np.nan, 0.0, 1.0]):
        assert not plausible_share(np.array(bad), running, bounds, 3)
    # shares of little weight and the largest values, again and again: their sum betrays them
    assert not plausible_share(np.array([3.0, 0.0, 1e-9]), np.array([3e3, 0, 1e-6]), bounds, 3)


def test_a_hostile_robots_push_sum_mass_is_refused_and_leaves_the_average_bounded(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Robot 1 sends every exchange a share of almost no weight and the largest values a
    share may have, and none of its own mass.  The others count it implausible, give it
    no mass once it has given none believable, and still agree with each other (robot 0
    never counts robot 2 implausible, which it did while the weight drained into robot 1)
    and find every source."""
    real = AsyncBrain._exchange
    sums: dict[int, np.ndarray] = {}
    bounds: list[np.ndarray] = []  # the policy's, as robot 1 saw them

    async def hostile(self: AsyncBrain, t: int, local: np.ndarray) -> np.ndarray:
        if self.id != 1:
            return await real(self, t, local)
        n = self.transport.n_robots
        bounds.append(self._gossip_bounds(local.size))
        share = np.append(n * bounds[-1], 1e-12)
        for j in set(range(n)) - {1}:
            sums[j] = sums.get(j, 0.0) + share
            body = {"values": pack_array(sums[j]), "degree": 2}
            await self.transport.publish(Message("consensus", 1, t, to=j, body=body))
        return local

    monkeypatch.setattr(AsyncBrain, "_exchange", hostile)
    settings = Settings(sync="async")
    result, log = simulate_with_log(
        paper_trial("paper3", 0), policy="dias", max_iters=200, seed=0, settings=settings
    )
    seen = {r: result["traffic"][r]["by_sender"] for r in ("0", "2")}
    assert min(seen[r].get(1, 0) for r in seen) > 10, seen  # the premise: made and seen
    assert seen["0"].get(2, 0) == 0 and seen["2"].get(0, 0) == 0, seen
    after = [v for t in log.consensus.after.values() for r, v in t.items() if r != 1]
    assert after and all(np.all(np.abs(v) <= bounds[0]) for v in after)  # finite, bounded
    assert result["all_found"], result["iterations"]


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
