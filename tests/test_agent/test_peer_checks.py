"""agent.peer_checks and the brain's safe arithmetic: a peer's data is believed only if
the world allows it, each drop is counted against its sender, and no refusal, failed
request or non-finite control ends a robot."""

from __future__ import annotations

import asyncio
import functools

import numpy as np

from agent.consensus import average_consensus
from agent.peer_checks import SampleBudget, adopt_backed, new_claims
from agent.policies.dias import DiasPolicy
from agent.policy import Decision
from agent.samples import handed_to
from swarm.link.memory import MemoryBus
from swarm.link.transport import TransportStats
from swarm.wire.messages import Message, pack_array


def test_a_sample_beyond_the_sensors_range_or_a_robots_pace_is_dropped_and_counted() -> None:
    stats = TransportStats()
    budget = SampleBudget((-0.1, 0.3), stats)
    assert budget.accept(1, 0, [0.2])  # one sample by iteration 0
    assert not budget.accept(1, 1, [1e300])  # beyond the range
    assert not budget.accept(1, 1, [0.1, 0.1])  # 3 samples by iteration 1
    assert budget.accept(1, 1, [0.1])
    assert not budget.accept(2, 5, [0.0] * 30_000)  # the flood of 30 000 samples
    assert budget.accept(2, 5, [0.0] * 6)
    assert stats.implausible == 3 and stats.by_sender == {1: 2, 2: 1}
    budget.forget(1)  # robot 1 back from a restart sends its own afresh
    assert budget.accept(1, 2, [0.0] * 3)


def test_a_neighbours_extreme_gossip_is_absent_and_counted_against_it() -> None:
    """The tester's +-1.7e308: finite, so valid, and it overflowed the controller."""

    async def main() -> tuple[np.ndarray, TransportStats]:
        bus = MemoryBus(3)
        for j, v in ((1, 1.7e308), (2, 0.5)):
            body = {"values": pack_array(np.full(3, v)), "degree": 1}
            await bus.endpoint(j).publish(Message("consensus", j, 0, 1, to=0, body=body))
        ep = bus.endpoint(0)
        x = await average_consensus(
            ep, 0, np.ones(3), [1, 2], rounds=1, timeout=1.0, bounds=np.full(3, 2.0)
        )
        return x, ep.stats

    x, stats = asyncio.run(main())
    np.testing.assert_allclose(x, 1.0 + (0.5 - 1.0) / 3)  # robot 2's term alone, w = 1/3
    assert stats.delivered == 2 and stats.implausible == 1 and stats.by_sender == {1: 1}


def test_dias_bounds_its_gossip_by_the_orthonormal_cosine_basis() -> None:
    """On the unit square h_k is 1, 1/sqrt 2 or 1/2 for 0, 1 or 2 non-zero indices, so a
    coefficient of a density or a time average is within 1, sqrt 2 or 2."""
    from fieldsim import paper_trial

    policy = DiasPolicy()
    bounds = policy.gossip_bounds(_brain(policy, paper_trial("paper3", 0)).view)
    k = policy.basis.k
    expected = np.array([1.0, 2**0.5, 2.0])[(k > 0).sum(axis=1)]
    np.testing.assert_allclose(bounds, np.concatenate([expected, expected]), rtol=1e-8)


def test_a_source_claim_the_field_does_not_back_is_dropped_and_counted() -> None:
    def declared(j: int, ids: list[int], positions: list) -> Message:
        return Message("sources", j, 3, body={"ids": ids, "positions": positions})

    got = {
        1: declared(1, [0, 1, 2], [(0.0, 0.0), (5.0, 5.0), (1.0, 1.0)]),
        2: declared(2, [1, 4], [(5.0, 5.0), (2.0, 2.0)]),
    }
    known = {4: (2.0, 2.0)}
    claims = new_claims(got, known)
    assert claims == {(0, (0.0, 0.0)): 1, (1, (5.0, 5.0)): 1, (2, (1.0, 1.0)): 1}
    stats = TransportStats()
    adopt_backed(claims, {"ids": (1,), "positions": ((5.0, 5.0),)}, known, stats)
    assert known == {4: (2.0, 2.0), 1: (5.0, 5.0)}
    assert stats.unconfirmed == 2 and stats.by_sender == {1: 2}


def _brain(policy, scenario):
    from agent.brain import Brain

    bus = MemoryBus(scenario.n_robots, bounds=scenario.map)
    start = scenario.robot_starts[0]
    return Brain(0, start, scenario.map, bus.endpoint(0), policy, None, 0)


def test_a_control_that_is_not_finite_holds_the_robot_where_it_is() -> None:
    from fieldsim import paper_trial

    brain = _brain(DiasPolicy(), paper_trial("paper3", 0))
    brain.state[2:] = (0.3, -0.2)  # moving
    before = brain.position.copy()
    brain.mpc = lambda state, goal: np.array([np.nan, 0.0])  # a solver's failure
    decision = Decision("seeking", target=np.array([5.0, 5.0]))
    asyncio.run(brain.move(brain.control(decision), decision))
    np.testing.assert_array_equal(brain.position, before)
    assert np.array_equal(brain.state[2:], [0.0, 0.0]) and brain.transport.stats.held == 1


def test_refused_measurements_never_end_a_robot(monkeypatch) -> None:
    """A field that lets no robot move (a speed bound of a micrometre) refuses every
    measurement after the first: the robots carry on to the cap, counting each refusal."""
    import dias.sim
    from dias.sim import simulate
    from fieldsim import paper_trial
    from fieldsim.service import FieldService

    monkeypatch.setattr(dias.sim, "FieldService", functools.partial(FieldService, max_step=1e-7))
    r = simulate(paper_trial("paper3", 0), policy="dias", max_iters=12)
    refused = [r["traffic"][str(i)]["refused"] for i in range(3)]
    assert all(n >= 8 for n in refused), refused  # the premise: refusals happened
    assert r["iterations_run"] == 12 and not r["all_found"]


def test_a_robot_takes_only_the_samples_labelled_for_it() -> None:
    """One samples message goes to every peer; a sample is for its owner alone, and what a
    sender labels for others costs the receiver's budget nothing."""
    body = {
        "points": [(1.0, 1.0), (2.0, 2.0), (3.0, 3.0), (4.0, 4.0)],
        "values": [0.1, 0.2, 0.3, 0.4],
        "owners": [2, 0, 2, 1],
    }
    assert handed_to(2, body) == ([(1.0, 1.0), (3.0, 3.0)], [0.1, 0.3])
    assert handed_to(0, body) == ([(2.0, 2.0)], [0.2])
    assert handed_to(3, body) == ([], [])
    budget = SampleBudget(None, TransportStats())
    assert budget.accept(5, 1, handed_to(2, body)[1])  # 2 by iteration 1: the pace allows it
    assert not budget.accept(5, 1, handed_to(2, {**body, "owners": [2] * 4})[1])


def test_in_an_asynchronous_run_a_peers_pace_is_counted_in_its_fastest_period() -> None:
    """Its t counts ticks: a peer stepping at most every 9 ticks has made 11 samples by
    tick 90 (at ticks 0, 9, ..., 90), never 12; one a tick (the lockstep bound read in
    ticks) would let a hostile peer hand over 9 times a robot's share."""
    budget = SampleBudget(None, TransportStats())
    budget.per = 9
    assert budget.accept(1, 90, [0.1] * 11)
    assert not budget.accept(2, 90, [0.1] * 12)
