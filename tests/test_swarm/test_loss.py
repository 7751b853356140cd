"""The loss rules: independent, bursty (Gilbert-Elliott) and a link outage, each checked
against what its definition says, and the same losses in both bodies."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from procs import ENV, local_cmd

from dias.sim import simulate
from fieldsim import paper_trial
from swarm.link.loss import LossModel


def _runs(kept: list[bool]) -> list[int]:
    """Lengths of the runs of lost messages."""
    out, n = [], 0
    for k in kept:
        if not k:
            n += 1
        elif n:
            out.append(n)
            n = 0
    return out


@pytest.mark.parametrize("enter, leave", [(0.05, 0.5), (0.2, 0.2), (0.1, 0.02)])
def test_bursts_have_the_chains_share_and_length(enter: float, leave: float) -> None:
    """Stationary share of bad iterations enter/(enter+leave), mean burst 1/leave: the two
    closed forms of a two-state Markov chain, over 8 links of 20 000 iterations."""
    model = LossModel(burst=(enter, leave), seed=4)
    kept = [
        [model.keep(s, d, "consensus", t, 1) for t in range(20_000)]
        for s, d in [(0, 1), (1, 0), (0, 2), (2, 0), (1, 2), (2, 1), (3, 4), (4, 3)]
    ]
    share = 1 - np.mean(kept)
    bursts = [n for link in kept for n in _runs(link)]
    assert share == pytest.approx(enter / (enter + leave), rel=0.1)
    assert np.mean(bursts) == pytest.approx(1 / leave, rel=0.1)
    # a chain per link, not one shared: the links' bursts differ
    assert kept[0] != kept[1]


def test_a_burst_is_a_pure_function_of_link_and_iteration() -> None:
    """Asked in any order, by any instance, the same answer (both bodies rely on it)."""
    a, b = LossModel(burst=(0.1, 0.3), seed=9), LossModel(burst=(0.1, 0.3), seed=9)
    ts = list(range(500))
    forward = [a.keep(0, 1, "consensus", t, 2) for t in ts]
    backward = [b.keep(0, 1, "consensus", t, 2) for t in reversed(ts)][::-1]
    assert forward == backward
    assert forward != [
        LossModel(burst=(0.1, 0.3), seed=10).keep(0, 1, "consensus", t, 2) for t in ts
    ]
    assert all(a.keep(0, 1, "state", t, 0) for t in ts)  # only the lossy kinds


def test_an_outage_cuts_one_link_both_ways_for_its_iterations() -> None:
    model = LossModel(outage=(0, 2, 5, 8), kinds=frozenset({"consensus", "state"}))
    for t in range(12):
        down = 5 <= t < 8
        assert model.keep(0, 2, "state", t, 0) is not down
        assert model.keep(2, 0, "consensus", t, 3) is not down
        assert model.keep(0, 1, "consensus", t, 3) and model.keep(1, 2, "state", t, 0)
        assert model.keep(0, 2, "samples", t, 0)  # not a lossy kind here


def test_the_rules_round_trip_and_refuse_nonsense() -> None:
    model = LossModel(p=0.1, seed=3, burst=(0.1, 0.4), outage=(1, 2, 0, 4))
    assert LossModel.from_dict(json.loads(json.dumps(model.to_dict()))) == model
    assert set(LossModel(p=0.2).to_dict()) == {"p", "seed", "kinds"}  # old records unchanged
    for bad in [
        {"burst": (0.1, 0.0)},
        {"burst": (1.5, 0.5)},
        {"outage": (1, 1, 0, 3)},
        {"outage": (0, 1, 4, 4)},
        {"outage": (0, 1, -1, 4)},
    ]:
        with pytest.raises(ValueError):
            LossModel(**bad)


@pytest.mark.processes
def test_processes_lose_what_the_in_process_swarm_loses(tmp_path) -> None:
    """Independent, bursty and outage loss of every lossy kind together (gossip, state,
    samples, sources), over Zenoh processes: the same run as dias-sim's, bit for bit.  No
    robot waits out a deadline: each sends every live peer its samples message, empty when
    nothing is due, so a peer that lost our state still gets what it waits for."""
    kinds = ["consensus", "state", "samples", "sources"]
    loss_args = [
        "--loss",
        "0.2",
        "--loss-seed",
        "5",
        "--loss-kinds",
        ",".join(kinds),
        "--loss-burst",
        "0.1,0.5",
        "--loss-outage",
        "0,2,3,12",
    ]
    proc = subprocess.run(
        local_cmd(
            "--max-iters",
            "60",
            *loss_args,
            "--out",
            str(tmp_path),
            "--quiet",
        ),
        capture_output=True,
        text=True,
        timeout=300,
        env=ENV,
    )
    assert proc.returncode == 0, proc.stderr
    zenoh = json.loads((tmp_path / "result.json").read_text())
    loss = LossModel(
        p=0.2,
        seed=5,
        kinds=frozenset(kinds),
        burst=(0.1, 0.5),
        outage=(0, 2, 3, 12),
    )
    sim = simulate(paper_trial("paper3", 0), max_iters=60, loss=loss)
    assert zenoh["loss"] == sim["loss"] == loss.to_dict()
    for key in ("iterations", "trajectories", "modes", "targets", "sources", "wrmse"):
        assert zenoh[key] == sim[key], key
    assert sum(c["lost"] for c in zenoh["traffic"].values()) > 0
    assert all(c["timeouts"] == 0 for c in zenoh["traffic"].values())
    # the same messages lost (the other counters differ by body: the memory bus hands every
    # robot the observers' estimates too, a Zenoh robot subscribes only to what it reads)
    assert {r: c["lost"] for r, c in zenoh["traffic"].items()} == {
        r: c["lost"] for r, c in sim["traffic"].items()
    }


@pytest.mark.slow
def test_a_robot_that_missed_the_last_declaration_searches_on_without_waiting() -> None:
    """Sources messages lost at 50%: some robot misses the declaration that completed the
    search.  The supervisor answers only for the asker's own ids (a robot learns nothing
    of the swarm's progress from it), so that robot searches on alone until it finds the
    rest itself, and never waits out a deadline for the peers that left."""
    loss = LossModel(p=0.5, seed=3, kinds=frozenset({"consensus", "state", "samples", "sources"}))
    uneven = 0
    for trial in range(3):
        r = simulate(paper_trial("paper3", trial), max_iters=200, loss=loss)
        lengths = [len(tr) - 1 for tr in r["trajectories"]]  # iterations each robot ran
        assert r["all_found"] and min(lengths) == r["iterations"], (trial, lengths)
        assert r["iterations_run"] == max(lengths) < 200  # the last one found them itself
        uneven += max(lengths) > r["iterations"] + 1
        assert all(c["timeouts"] == 0 for c in r["traffic"].values())
    assert uneven >= 1  # the case happened: some robot did miss the last declaration
