"""End to end: a short in-process trial, and a run as a pure function of its inputs."""

from __future__ import annotations

import asyncio
import random

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from dias.sim import run_swarm, simulate
from fieldsim import paper_trial
from swarm.link.loss import LossModel
from swarm.link.memory import MemoryTransport

SCHEDULE_FREE = ("timing", "decision_ms_median")


def _comparable(result: dict) -> dict:
    return {k: v for k, v in result.items() if k not in SCHEDULE_FREE}


def test_short_trial_end_to_end() -> None:
    sc = paper_trial("paper3", 0)
    r = simulate(sc, max_iters=20)
    assert r["iterations_run"] == 20
    assert r["all_found"] is False and r["iterations"] == 20
    assert r["found_rule"] == "authors"
    assert len(r["trajectories"]) == 3
    for traj in r["trajectories"]:
        pts = np.array(traj)
        assert pts.shape == (21, 2)
        assert np.all((pts >= 0) & (pts <= 10))
        assert np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1)) < 1.5
    assert [m[:5] for m in r["modes"][0][:5]] == ["warmu"] * 5
    assert len(r["wrmse"]) == 20 and r["wrmse"][-1] < r["wrmse"][0]
    assert 0 < r["decision_ms_median"] < 1000


def test_full_trial_finds_all_sources_when_the_paths_say_so() -> None:
    """Independent of the scoring: under the authors' rule a source is found at the first
    iteration whose move ended, seeking, within d of it; the run is as long as the latest."""
    sc = paper_trial("paper3", 0)
    r = simulate(sc, max_iters=150)
    assert r["all_found"] and r["iterations_run"] == r["iterations"]
    d, first_pass = sc.found_radius, []
    for src in sc.sources:
        hits = [
            t + 1
            for robot, traj in enumerate(r["trajectories"])
            for t, p in enumerate(traj[1:])
            if r["modes"][robot][t] == "seeking" and np.hypot(*(np.array(p) - src.position)) <= d
        ]
        first_pass.append(min(hits))
    assert [s["found_at"] for s in r["sources"]] == first_pass
    assert r["iterations"] == max(first_pass)


def test_same_inputs_same_bytes() -> None:
    sc = paper_trial("paper5", 3)
    a = simulate(sc, max_iters=15, seed=4)
    b = simulate(sc, max_iters=15, seed=4)
    assert _comparable(a) == _comparable(b)
    c = simulate(sc, max_iters=15, seed=5)
    assert c["wrmse"] != a["wrmse"]  # the seed reaches the measurement noise


@pytest.mark.parametrize("shuffle_seed", [1, 2])
def test_scheduling_and_arrival_order_do_not_matter(monkeypatch, shuffle_seed: int) -> None:
    """Random extra yields before every publish reorder tasks and arrivals; bits stay."""
    sc = paper_trial("paper3", 5)
    loss = LossModel(p=0.2, seed=3)
    reference = simulate(sc, max_iters=12, loss=loss)
    rng = random.Random(shuffle_seed)
    original = MemoryTransport.publish

    async def jittery_publish(self, msg):
        for _ in range(rng.randrange(4)):
            await asyncio.sleep(0)
        await original(self, msg)

    monkeypatch.setattr(MemoryTransport, "publish", jittery_publish)
    with threadpool_limits(limits=1):
        shuffled, _ = asyncio.run(run_swarm(sc, max_iters=12, loss=loss))
    assert _comparable(shuffled) == _comparable(reference)


@pytest.mark.slow
def test_a_robot_killed_in_process_changes_nothing_before_its_death_and_is_listed() -> None:
    """--kill 1@10: iterations 0-9 are the unbroken run's, bit for bit (a death cannot
    change the past); then robot 1 publishes nothing more, the others find every source
    without it, and result.json lists it lost at 10 with no counters of its own."""
    trial = paper_trial("paper3", 0)
    unbroken = simulate(trial)
    killed = simulate(trial, kills={1: 10})
    assert killed["robots_lost"] == [{"robot": 1, "at": 10}]
    assert len(killed["trajectories"][1]) == 11 and "1" not in killed["traffic"]
    for r in range(3):
        assert killed["trajectories"][r][:11] == unbroken["trajectories"][r][:11]
    assert killed["wrmse"][:10] == unbroken["wrmse"][:10]
    assert killed["trajectories"][0][11:] != unbroken["trajectories"][0][11:]
    assert killed["all_found"]
    assert simulate(trial, kills={1: 10})["trajectories"] == killed["trajectories"]


@pytest.mark.slow
def test_a_robot_restarted_in_process_rejoins_five_iterations_after_the_swarm() -> None:
    """--kill 1@10 --restart 1@20: the new robot 1 asks the field (latest iteration 20,
    the first state message of 20 having started it), joins at 20 + JOIN_LEAD, nobody
    waits out a deadline for it, it finishes with the others, and the run is as
    repeatable as any other in process."""
    from agent.rejoin import JOIN_LEAD

    trial = paper_trial("paper3", 0)
    once = simulate(trial, kills={1: 10}, restarts={1: 20})
    assert once["robots_rejoined"] == [{"robot": 1, "lost_at": 10, "at": 20 + JOIN_LEAD}]
    assert once["robots_lost"] == [] and once["all_found"]
    assert all(c["timeouts"] == 0 for c in once["traffic"].values()) and "1" in once["traffic"]
    back = len(once["trajectories"][1]) - 11  # its estimates after the join
    assert back == once["iterations_run"] - (20 + JOIN_LEAD)
    assert _comparable(simulate(trial, kills={1: 10}, restarts={1: 20})) == _comparable(once)


def test_a_declaration_counts_only_where_its_source_is() -> None:
    """Robot 1 declared ids 0, 1, 2 at one wrong place in its first iteration, and the
    result said "all 3 found in 1 iteration".  The scoring believes only what the truth
    backs: the result is the honest run's."""
    from agent.estimate.grid import Grid
    from dias.metrics import RunLog
    from swarm.wire.messages import Message

    scenario = paper_trial("paper3", 0)
    messages: list[Message] = []
    honest = simulate(scenario, max_iters=60, recorder=messages.append)
    lie = Message("sources", 1, 0, body={"ids": (0, 1, 2), "positions": ((0.5, 0.5),) * 3})
    log = RunLog(3, Grid(scenario.map, 50), scenario)
    for msg in [lie, *messages]:
        log(msg)
    scored = log.result(scenario, 60)
    assert honest["iterations"] > 1 and scored["sources"] == honest["sources"]
    assert scored["iterations"] == honest["iterations"]
