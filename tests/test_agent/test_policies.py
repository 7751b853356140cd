"""The baselines plug into the same brain, and the oracle really is a lower bound."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from agent.params import tunables
from agent.policies import POLICIES, make_policy
from agent.policies.doss import DossPolicy
from agent.policies.gmes import GmesPolicy
from agent.policies.oracle import greedy_split, split_sources
from agent.policy import SHARING
from dias.sim import simulate
from fieldsim import paper_trial
from swarm.wire.messages import MODES


@pytest.mark.parametrize("name", sorted(POLICIES))
def test_each_policy_runs_in_the_same_brain(name: str) -> None:
    r = simulate(paper_trial("paper3", 0), policy=name, max_iters=15)
    assert r["policy"] == name
    assert len(r["trajectories"]) == 3
    for traj, modes in zip(r["trajectories"], r["modes"], strict=True):
        assert np.array(traj).shape == (16, 2)
        assert set(modes) <= set(MODES)


@pytest.mark.parametrize("cls", [DossPolicy, GmesPolicy])
def test_shared_data_baselines_draw_the_same_targets_on_every_robot(cls) -> None:
    policies: list = []

    def factory():
        policies.append(cls())
        return policies[-1]

    r = simulate(paper_trial("paper3", 0), policy=factory, max_iters=40)
    assert r["policy"] == cls.name
    histories = [p.history for p in policies]
    assert len(histories) == 3 and len(histories[0]) >= 2
    assert all(h == histories[0] for h in histories)
    for _, targets in histories[0]:
        assert len({tuple(p) for p in targets.values()}) == 3  # one distinct target each
    assert all(set(m) == {"seeking"} for m in r["modes"])


def test_registry_knows_the_baselines_and_the_oracle_needs_the_scenario() -> None:
    assert set(POLICIES) == {"dias", "dias_gmes", "dias_plus", "doss", "gmes", "greedybo", "oracle"}
    assert make_policy("greedybo").name == "greedybo"
    with pytest.raises(ValueError, match="the oracle needs the scenario"):
        make_policy("oracle")
    assert make_policy("oracle", paper_trial("paper3", 0)).name == "oracle"


@pytest.mark.parametrize(("set_name", "trial"), [("paper3", 0), ("paper3", 1), ("paper5", 0)])
def test_oracle_finds_everything_faster_than_dias(set_name: str, trial: int) -> None:
    sc = paper_trial(set_name, trial)
    oracle = simulate(sc, policy="oracle", max_iters=200)
    assert oracle["all_found"] is True
    dias = simulate(sc, policy="dias", max_iters=200)
    assert dias["all_found"] is True
    assert oracle["iterations"] < dias["iterations"]


def _tour_lengths(split: list, sources: list, starts: list) -> list[float]:
    """Each robot's straight-line tour from its start through its sources, in order."""
    return [
        sum(math.dist(a, b) for a, b in itertools.pairwise([start, *(sources[k] for k in tour)]))
        for start, tour in zip(starts, split, strict=True)
    ]


def _brute_force_longest(sources: list, starts: list) -> float:
    """Independent reference: every assignment, every order, the smallest longest tour."""
    best = math.inf
    for owner in itertools.product(range(len(starts)), repeat=len(sources)):
        longest = 0.0
        for r, start in enumerate(starts):
            mine = [sources[k] for k in range(len(sources)) if owner[k] == r]
            shortest = min(
                sum(math.dist(a, b) for a, b in itertools.pairwise([start, *order]))
                for order in itertools.permutations(mine)
            )
            longest = max(longest, shortest)
        best = min(best, longest)
    return best


def test_oracle_split_on_an_obvious_case() -> None:
    starts = [(0.0, 0.0), (10.0, 0.0)]
    sources = [(1.0, 1.0), (2.0, 1.0), (9.0, 1.0), (8.0, 1.0)]
    split = split_sources(sources, starts)
    assert split == [(0, 1), (2, 3)]
    assert max(_tour_lengths(split, sources, starts)) == pytest.approx(
        _brute_force_longest(sources, starts)
    )


def test_oracle_split_minimises_the_longest_tour() -> None:
    rng = np.random.default_rng(3)
    for _ in range(3):
        starts = [tuple(p) for p in rng.uniform(0, 10, (3, 2))]
        sources = [tuple(p) for p in rng.uniform(0, 10, (5, 2))]
        split = split_sources(sources, starts)
        assert sorted(k for tour in split for k in tour) == list(range(5))
        assert max(_tour_lengths(split, sources, starts)) == pytest.approx(
            _brute_force_longest(sources, starts)
        )
        assert split_sources(sources, starts) == split  # every robot computes the same


def test_greedy_split_covers_every_source_once() -> None:
    rng = np.random.default_rng(0)
    starts = [tuple(p) for p in rng.uniform(0, 10, (4, 2))]
    sources = [tuple(p) for p in rng.uniform(0, 10, (12, 2))]
    split = split_sources(sources, starts)  # beyond the exact bounds: greedy
    assert split == greedy_split(sources, starts)
    assert sorted(k for tour in split for k in tour) == list(range(12))


@pytest.mark.slow
def test_greedybo_finds_every_source_on_paper3_trial0() -> None:
    r = simulate(paper_trial("paper3", 0), policy="greedybo", max_iters=400)
    assert r["all_found"] is True, f"GreedyBO stopped at {r['iterations']} iterations"


@pytest.mark.parametrize("name", sorted(POLICIES))
def test_each_policy_declares_what_it_needs_and_its_tunables_round_trip(name: str) -> None:
    sc = paper_trial("paper3", 0)
    policy = make_policy(name, sc)
    assert policy.share_samples in SHARING
    assert callable(policy.model) and policy.mpc.horizon >= 1
    params = tunables(policy)
    assert params, "every policy has tunables reachable from -p"
    # every tunable can be set by name from a string, and comes back as it was set
    for key, value in params.items():
        raw = ",".join(map(str, value)) if isinstance(value, tuple) else str(value)
        assert tunables(make_policy(name, sc, [(key, raw)]))[key] == value
    bumped = {k: v for k, v in params.items() if isinstance(v, int) and not isinstance(v, bool)}
    key = sorted(bumped)[0]
    assert tunables(make_policy(name, sc, [(key, str(bumped[key] + 1))]))[key] == bumped[key] + 1


def test_unknown_or_bad_policy_parameters_fail_when_built() -> None:
    with pytest.raises(
        ValueError, match=r"policy greedybo has no parameter 'beta' \(it has: ucb_beta"
    ):
        make_policy("greedybo", params=[("beta", "3")])
    with pytest.raises(ValueError, match="mpc: horizon must be an integer >= 1"):
        make_policy("dias", params=[("mpc.horizon", "0")])
    with pytest.raises(ValueError, match="dias: alpha must be a finite number"):
        make_policy("dias", params=[("alpha", "inf")])
    with pytest.raises(ValueError, match="gmes search: steps must be an integer >= 0"):
        make_policy("dias_gmes", params=[("seeker.search.steps", "-1")])


def test_every_parameter_has_a_meaning_and_help_lists_it_with_its_default() -> None:
    """-p NAME=VALUE reaches each of these; --help shows each with its default and a line."""
    from agent.cli_args import setting_names
    from agent.params import described
    from agent.settings import Settings
    from fieldsim import paper_trial

    shown = setting_names()
    items = Settings().described()
    for name in sorted(POLICIES):
        items += described(make_policy(name, paper_trial("paper3", 0)))
    missing = sorted({n for n, _, why in items if not why})
    assert missing == [] and len(items) > 100
    for name, _, why in items:
        assert why in shown and f"  {name}=" in shown, name
    assert "  beta=2.0 " in shown and "  gp.max_iter=30 " in shown
