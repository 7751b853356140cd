"""The hard sets (hard4, hard6, hard8): the committed file is what the generator makes,
every trial keeps every rule (measured here with scipy, not the generator's code), and the
sets can be chosen wherever a paper set can."""

from __future__ import annotations

import argparse
import json
from importlib import resources

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from dias.bench.cli import build_parser
from dias.bench.table import table_md
from dias.bench.tasks import load_sets
from fieldsim import HARD_SETS, PAPER_SETS, SETS, ScenarioError, n_trials, paper_trial
from fieldsim.cli_args import add_scenario_arguments
from fieldsim.cli_args import main as scenario_main
from fieldsim.hard import dumps, hard_sets
from fieldsim.paper import provenance

TEXT = resources.files("fieldsim").joinpath("data", "hard_scenarios.json").read_text("utf-8")
CORNERS = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]  # start group k: corner k
TRIALS = [(name, t) for name in HARD_SETS for t in range(30)]


def test_the_committed_file_is_what_the_seeded_generator_makes() -> None:
    made = hard_sets()
    assert made == json.loads(TEXT)
    assert dumps(made) == TEXT
    assert hard_sets() == made  # seeded: the same twice


def test_provenance_says_ours_by_which_function_and_seeds() -> None:
    text = provenance("hard4")
    assert text == json.loads(TEXT)["provenance"] == provenance("hard8")
    assert "not the paper's" in text and "fieldsim.hard.hard_sets()" in text
    assert "hard4: 4, hard6: 6, hard8: 8" in text
    assert "LingpengChen" in provenance("paper3") and "LingpengChen" not in text


def test_sets_and_counts() -> None:
    assert HARD_SETS == ("hard4", "hard6", "hard8")
    assert (*PAPER_SETS, *HARD_SETS, "swarm6", "swarm10", "swarm50") == SETS
    assert [n_trials(s) for s in HARD_SETS] == [30, 30, 30]
    with pytest.raises(ScenarioError, match=r"trial 30 is out of range for hard6 \(0-29\)"):
        paper_trial("hard6", 30)


@pytest.mark.parametrize(("name", "trial"), TRIALS, ids=[f"{n}-{t}" for n, t in TRIALS])
def test_every_trial_keeps_every_rule(name: str, trial: int) -> None:
    sc = paper_trial(name, trial)
    assert sc.name == f"{name}/trial{trial:02d}"
    assert sc.map == ((0.0, 10.0), (0.0, 10.0))
    assert (sc.noise_std, sc.found_radius, sc.model) == (0.001, 0.4, "gaussian")
    assert (sc.n_sources, sc.n_robots) == (int(name[4:]), 3)

    pos = np.array([s.position for s in sc.sources])
    assert np.all((pos >= 0) & (pos <= 10))  # on the map
    gaps = pdist(pos)
    assert gaps.min() >= 1.5  # not on top of each other
    assert np.any((gaps >= 1.5) & (gaps <= 2.2))  # a close pair
    edge = np.minimum(pos, 10 - pos).min(axis=1)
    assert np.any((edge >= 0.8) & (edge <= 1.3))  # a source near an edge
    assert edge.min() >= 0.8  # none nearer than that
    assert all(0.75 <= s.variance <= 0.95 and 1.0 <= s.weight <= 1.1 for s in sc.sources)

    robots = np.array(sc.robot_starts)
    corner = np.array(CORNERS[trial % 3])
    assert np.all(np.abs(robots - corner) <= 1.5)  # in the 1.5 m box of corner k
    assert np.all((robots >= 0) & (robots <= 10))
    assert pdist(robots).min() >= 0.3


@pytest.mark.parametrize("name", HARD_SETS)
def test_trial_is_three_times_map_plus_start_group(name: str) -> None:
    maps = []
    for m in range(10):
        group = [paper_trial(name, 3 * m + k) for k in range(3)]
        assert group[0].sources == group[1].sources == group[2].sources
        assert len({g.robot_starts for g in group}) == 3
        maps.append(group[0].sources)
    assert len(set(maps)) == 10
    # variances and weights are drawn, not fixed: they spread over their ranges
    v = [s.variance for m in maps for s in m]
    w = [s.weight for m in maps for s in m]
    assert min(v) < 0.78 and max(v) > 0.92 and min(w) < 1.01 and max(w) > 1.09


def test_scenario_options_take_the_hard_sets(capsys) -> None:
    assert scenario_main(["--set", "hard8"]) == 0
    assert capsys.readouterr().out == "3\n"
    assert scenario_main(["--set", "hard6", "--trial", "29", "--robots", "2"]) == 0
    assert capsys.readouterr().out == "2\n"
    assert scenario_main(["--set", "hard4", "--trial", "30"]) == 2
    assert "out of range for hard4" in capsys.readouterr().err
    p = argparse.ArgumentParser()
    add_scenario_arguments(p)
    assert "hard4, hard6, hard8: ours" in " ".join(p.format_help().split())


def _bench_args(*words: str) -> argparse.Namespace:
    return build_parser().parse_args([*words, "--algorithms", "dias"])


def test_bench_runs_hard_sets_only_when_asked() -> None:
    assert list(load_sets(_bench_args("--trials", "1"))) == list(PAPER_SETS)
    sets = load_sets(_bench_args("--sets", "hard4,hard8"))
    assert list(sets) == ["hard4", "hard8"]
    assert [t for t, _ in sets["hard4"]] == list(range(30))
    assert sets["hard8"][7][1] == paper_trial("hard8", 7)
    assert "hard4, hard6, hard8: ours" in " ".join(build_parser().format_help().split())


def test_bench_table_compares_with_the_authors_on_paper_sets_only() -> None:
    rec = {"algorithm": "dias", "iterations": 50, "all_found": True, "found_rule": "authors"}
    hard, _ = table_md([rec | {"set": "hard6"}], ("dias",), ["hard6"], 300, "c", figure=False)
    assert "hard6" in hard and "authors' recorded figures" not in hard
    both, _ = table_md(
        [rec | {"set": "hard6"}, rec | {"set": "paper3"}],
        ("dias",),
        ["paper3", "hard6"],
        300,
        "c",
        figure=False,
    )
    beside = both.split("## Ours beside the authors' recorded figures")[1].splitlines()
    rows = [line for line in beside if line.startswith("| paper3 |")]
    assert len(rows) == 1 and "50.3" in rows[0]  # the authors' DIAS on 3 sources
    assert not any(line.startswith("| hard6 |") for line in beside)


def test_swarm50_is_fifty_robots_and_thirty_sources_on_a_30_m_map() -> None:
    assert n_trials("swarm50") == 10
    for trial in range(n_trials("swarm50")):
        sc = paper_trial("swarm50", trial)
        assert (sc.n_robots, sc.n_sources, sc.map) == (50, 30, ((0.0, 30.0), (0.0, 30.0)))
        src = np.array([s.position for s in sc.sources])
        starts = np.array(sc.robot_starts)
        assert pdist(src).min() >= 2.0 and src.min() >= 1.5 and src.max() <= 28.5
        assert pdist(starts).min() >= 0.5
        assert pdist(starts).max() <= 8.0  # all within a 4 m disc
