"""The consensus disagreement: hand-computed distances, the closed forms of Metropolis
gossip on a complete graph (one round is the exact average; no message, no averaging),
and an incomplete graph on the ten-robot swarms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.settings import Settings
from dias.disagreement import ConsensusLog
from dias.sim import simulate
from fieldsim import n_trials, paper_trial
from swarm.link.loss import LossModel
from swarm.wire.messages import CONSENSUS, ESTIMATE, Message, pack_array


def _feed(log: ConsensusLog, t: int, local: dict[int, list], after: dict[int, list]) -> None:
    for i, x in local.items():
        body = {"values": pack_array(np.array(x, float)), "degree": len(local) - 1}
        log(Message(CONSENSUS, i, t, 1, body=body))
    for i, x in after.items():
        log(Message(ESTIMATE, i, t, body={"consensus": pack_array(np.array(x, float))}))


def test_the_distances_are_those_computed_by_hand() -> None:
    log = ConsensusLog()
    # two robots, vectors (c_k | I_k) of two halves with one entry each
    # locals (0 | 4) and (2 | 0): average (1 | 2); each is 1 from it on c_k, 2 on I_k
    # after the rounds (0.5 | 2) and (1.5 | 2): 0.5 from it on c_k, 0 on I_k
    _feed(log, 0, {0: [0, 4], 1: [2, 0]}, {0: [0.5, 2], 1: [1.5, 2]})
    s = log.summary()
    assert s is not None and s["iterations"] == 1 and s["density"] == 1.0
    assert s["c_k"] == {"before": 1.0, "after": 0.5, "remaining": 0.5}
    assert s["I_k"] == {"before": 2.0, "after": 0.0, "remaining": 0.0}
    # a second iteration adds to both sums: remaining is sum(after) / sum(before)
    _feed(log, 1, {0: [0, 0], 1: [4, 0]}, {0: [2, 0], 1: [2, 0]})
    s = log.summary()
    assert s["c_k"]["remaining"] == pytest.approx(0.5 / 3.0)
    assert s["I_k"]["remaining"] == 0.0  # no spread at t=1 adds nothing


def test_a_robot_missing_a_half_or_a_mismatched_length_is_left_out() -> None:
    log = ConsensusLog()
    _feed(log, 0, {0: [0, 4]}, {0: [0, 4]})  # one robot alone: nothing to agree on
    _feed(log, 1, {0: [0, 4, 1], 1: [2, 0, 1]}, {0: [1, 2, 1], 1: [1, 2, 1]})  # odd length
    assert log.summary() is None
    log(Message(ESTIMATE, 0, 2, body={"consensus": b"\x00" * 3}))  # not float64: ignored
    assert log.summary() is None


@pytest.mark.parametrize("rounds", [1, 5])
def test_on_a_complete_graph_one_round_is_the_exact_average(rounds: int) -> None:
    """Three robots, every pair neighbours (paper3 trial 0 keeps all three cells touching):
    Metropolis weights are 1/3 each, so one lossless round gives every robot the mean."""
    r = simulate(paper_trial("paper3", 0), max_iters=15, settings=Settings(consensus_rounds=rounds))
    c = r["consensus"]
    assert c["density"] == 1.0
    assert c["c_k"]["before"] > 0.1 and c["I_k"]["before"] > 0.01
    assert c["c_k"]["remaining"] < 1e-12 and c["I_k"]["remaining"] < 1e-12


def test_with_every_gossip_message_lost_nothing_is_averaged() -> None:
    r = simulate(paper_trial("paper3", 0), max_iters=15, loss=LossModel(p=1.0))
    c = r["consensus"]
    assert c["c_k"]["remaining"] == pytest.approx(1.0, abs=1e-12)
    assert c["I_k"]["remaining"] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.slow
def test_on_the_ten_robot_swarms_the_graph_is_incomplete_and_rounds_help() -> None:
    assert n_trials("swarm10") == 30 and n_trials("swarm6") == 30
    sc = paper_trial("swarm10", 1)
    assert (sc.n_robots, sc.n_sources, sc.name) == (10, 12, "swarm10/trial01")
    left = {}
    for rounds in (1, 5):
        r = simulate(sc, max_iters=12, settings=Settings(consensus_rounds=rounds))
        c = r["consensus"]
        assert c["density"] < 0.7  # far from complete: one round cannot reach everyone
        left[rounds] = c["c_k"]["remaining"]
    assert 0.2 < left[1] < 1.0 and left[5] < 0.7 * left[1]
    assert not math.isnan(left[5])
