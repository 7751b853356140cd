"""DoSS: shared data gives every robot the same GP and the same targets."""

from __future__ import annotations

import itertools

import numpy as np

from agent.policies.doss import suppressed_top
from agent.policies.held_targets import minmax_assignment
from dias.sim import simulate
from fieldsim import paper_trial


def test_minmax_assignment_matches_brute_force_and_suppression_spaces_picks() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        robots, targets = rng.uniform(0, 10, (4, 2)), rng.uniform(0, 10, (4, 2))
        p = minmax_assignment(robots, targets)
        brute = min(
            max(np.hypot(*(robots[i] - targets[q[i]])) for i in range(4))
            for q in itertools.permutations(range(4))
        )
        assert sorted(p) == [0, 1, 2, 3]
        assert max(np.hypot(*(robots[i] - targets[p[i]])) for i in range(4)) == brute
    score = rng.uniform(size=50 * 50)
    picks = suppressed_top(50, score, 3)
    assert picks[0] == int(np.argmax(score))
    for a, b in itertools.combinations(picks, 2):
        assert max(abs(a // 50 - b // 50), abs(a % 50 - b % 50)) > 5


def test_doss_finds_all_sources_on_paper3_trial0() -> None:
    """The authors recorded 110 +- 25 iterations for DoSS on paper3; this trial took 131."""
    r = simulate(paper_trial("paper3", 0), policy="doss", max_iters=400)
    assert r["all_found"], [s["found_at"] for s in r["sources"]]
    assert len(r["trajectories"]) == 3
