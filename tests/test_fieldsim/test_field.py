"""Tests for fieldsim against independent references (scipy, the raw JSON, geometry)."""

from __future__ import annotations

import json
import math
import os
import random
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from field_helpers import valid_scenario
from scipy.stats import multivariate_normal

from fieldsim import (
    PAPER_SETS,
    GaussianField,
    GroundTruth,
    Scenario,
    ScenarioError,
    Source,
    detect,
    measurement_noise,
    n_trials,
    paper_trial,
    random_scenario,
)
from fieldsim.paper import authors_results, provenance
from fieldsim.scenario import MAX_FILE_BYTES

RAW = json.loads(
    resources.files("fieldsim").joinpath("data", "paper_scenarios.json").read_text("utf-8")
)


# --- field -----------------------------------------------------------------


def test_field_matches_scipy_density() -> None:
    rng = np.random.default_rng(0)
    sources = [Source((2.0, 6.0), 0.8, 1.0), Source((8.0, 7.0), 0.9, 1.05), Source((5, 1), 0.3, 2)]
    pts = rng.uniform(-1, 11, size=(200, 2))
    expected = sum(
        s.weight * multivariate_normal(mean=s.position, cov=s.variance * np.eye(2)).pdf(pts)
        for s in sources
    )
    got = GaussianField(sources)(pts)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-300)


def test_field_shapes() -> None:
    f = GaussianField([Source((1.0, 1.0), 0.5, 1.0)])
    single = f(np.array([1.0, 1.0]))
    assert np.ndim(single) == 0
    assert float(single) == pytest.approx(1 / (2 * math.pi * 0.5))
    assert f(np.zeros((4, 5, 2))).shape == (4, 5)
    assert f([[1.0, 1.0], [2.0, 2.0]]).shape == (2,)
    with pytest.raises(ValueError):
        f(np.zeros((3, 3)))


def test_paper_peak_height() -> None:
    sc = paper_trial("paper3", 0)
    xs = np.linspace(0, 10, 1001)
    grid = np.stack(np.meshgrid(xs, xs, indexing="ij"), axis=-1)
    assert 0.16 <= float(sc.field()(grid).max()) <= 0.20
    # Every source peak in every trial is density-sized (overlaps lift a few slightly).
    for set_name in PAPER_SETS:
        for t in range(n_trials(set_name)):
            s = paper_trial(set_name, t)
            peaks = s.field()(np.array([src.position for src in s.sources]))
            assert np.all((peaks > 0.16) & (peaks < 0.21))


# --- noise -----------------------------------------------------------------


def test_noise_is_keyed_not_ordered() -> None:
    keys = [(7, r, i) for r in range(3) for i in range(20)]
    first = {k: measurement_noise(*k, std=0.01) for k in keys}
    shuffled = keys[:]
    random.Random(1).shuffle(shuffled)
    second = {k: measurement_noise(*k, std=0.01) for k in shuffled}
    assert first == second
    assert len(set(first.values())) == len(keys)
    assert measurement_noise(7, 0, 0, 0.01) != measurement_noise(8, 0, 0, 0.01)


def test_noise_statistics() -> None:
    std = 0.001
    draws = np.array([measurement_noise(3, r, i, std) for r in range(4) for i in range(5000)])
    assert abs(draws.std() - std) / std < 0.03
    assert abs(draws.mean()) < 4 * std / math.sqrt(draws.size)
    assert measurement_noise(3, 0, 0, 0.0) == 0.0


# --- paper sets ------------------------------------------------------------


def test_paper_counts() -> None:
    assert PAPER_SETS == ("paper3", "paper5", "paper7")
    assert [n_trials(s) for s in PAPER_SETS] == [40, 40, 30]


def test_paper_trial_mapping() -> None:
    sc = paper_trial("paper7", 3)  # 2 start sets -> case 1, start 1
    raw = RAW["scenarios"]["7"]
    assert [list(s.position) for s in sc.sources] == [
        [float(v) for v in p] for p in raw["source_cases"][1]
    ]
    assert [list(p) for p in sc.robot_starts] == [
        [float(v) for v in p] for p in raw["robot_starts"][1]
    ]
    assert [s.variance for s in sc.sources] == raw["source_variances"]
    assert [s.weight for s in sc.sources] == raw["source_weights"]
    assert sc.name == "paper7/trial03"
    s3 = paper_trial("paper3", 7)  # 4 start sets -> case 1, start 3
    assert [list(p) for p in s3.robot_starts] == RAW["scenarios"]["3"]["robot_starts"][3]
    assert [list(s.position) for s in s3.sources] == RAW["scenarios"]["3"]["source_cases"][1]
    assert s3.map == ((0.0, 10.0), (0.0, 10.0))
    assert s3.noise_std == RAW["noise_std"] and s3.found_radius == RAW["found_radius"]


def test_paper_out_of_range() -> None:
    with pytest.raises(ScenarioError, match=r"trial 40 is out of range for paper3 \(0-39\)"):
        paper_trial("paper3", 40)
    with pytest.raises(ScenarioError):
        paper_trial("paper7", -1)
    with pytest.raises(ScenarioError):
        paper_trial("paper9", 0)


def test_provenance_and_authors_results() -> None:
    assert "LingpengChen/source_seeking" in provenance()
    assert "results" in authors_results()


# --- scenario file format ----------------------------------------------------


def test_round_trip(tmp_path) -> None:
    sc = Scenario.from_dict(valid_scenario())
    assert Scenario.from_dict(sc.to_dict()) == sc
    assert sc.to_dict()["sources"][1] == {"position": [8.0, 7.0], "variance": 0.9, "weight": 1.05}
    path = tmp_path / "s.json"
    sc.save(path)
    assert Scenario.load(path) == sc
    paper = paper_trial("paper5", 13)
    paper.save(path)
    assert Scenario.load(path) == paper
    rnd = random_scenario(4, 9)
    rnd.save(path)
    assert Scenario.load(path) == rnd


def test_with_robots() -> None:
    sc = Scenario.from_dict(valid_scenario())
    assert sc.n_robots == 3
    two = sc.with_robots(2)
    assert two.robot_starts == sc.robot_starts[:2] and two.sources == sc.sources
    with pytest.raises(ScenarioError, match="scenario demo has only 3 robot starts; asked for 5"):
        sc.with_robots(5)


def _mutate(key, value):
    d = valid_scenario()
    if value is _DELETE:
        del d[key]
    else:
        d[key] = value
    return d


_DELETE = object()


def _bad_source(**kw) -> dict:
    d = valid_scenario()
    d["sources"][0].update(kw)
    return d


@pytest.mark.parametrize(
    "d, fragment",
    [
        (_mutate("sources", _DELETE), "missing key"),
        (_mutate("colour", 1), "unknown key"),
        (_bad_source(variance=-0.5), "variance"),
        (_bad_source(weight=0), "weight"),
        (_bad_source(position=[11.0, 3.0]), "off the map"),
        (_mutate("noise_std", float("nan")), "finite"),
        (_mutate("robot_starts", [[1, 1], [11.0, 3.0]]), "robot start 1 (11, 3) is off the map"),
        (_mutate("robot_starts", []), "'robot_starts' must be a non-empty list"),
        (_mutate("sources", []), "'sources' must be a non-empty list"),
        (_mutate("map", [[10, 0], [0, 10]]), "min < max"),
        (_mutate("found_radius", 0), "found_radius"),
        (_mutate("noise_std", -1), "noise_std"),
        (_mutate("noise_std", "0.1"), "number"),
        (_mutate("robot_starts", [[1, 2, 3]]), "pair"),
        ([1, 2], "object"),
    ],
)
def test_invalid_dicts(d, fragment) -> None:
    with pytest.raises(ScenarioError) as exc:
        Scenario.from_dict(d, origin="scenario file x.json")
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith("scenario file x.json: ")
    assert fragment in msg


def test_invalid_files(tmp_path) -> None:
    cases = {}
    cases["missing"] = tmp_path / "nope.json"
    bad = tmp_path / "bad.json"
    bad.write_text('{"map": [[0, 10], [0, 10]],\n "noise_std": }')
    cases["bad json"] = bad
    nan = tmp_path / "nan.json"
    nan.write_text(json.dumps(valid_scenario()).replace("0.001", "NaN"))
    cases["nan"] = nan
    cases["directory"] = tmp_path
    cases["device"] = Path("/dev/zero")  # endless: read with the cap, not its size (0)
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)  # no writer: opening it must not wait for one
    cases["fifo"] = fifo
    big = tmp_path / "big.json"
    big.write_bytes(b" " * (MAX_FILE_BYTES + 1))
    cases["too large"] = big
    says = {"device": "not a regular file", "fifo": "not a regular file"}
    says["directory"], says["too large"] = "not a regular file", "larger than 16 MiB"
    for label, path in cases.items():
        with pytest.raises(ScenarioError) as exc:
            Scenario.load(path)
        msg = str(exc.value)
        assert "\n" not in msg, label
        assert msg.startswith(f"scenario file {path}: "), label
        assert says.get(label, "") in msg, (label, msg)


def test_direct_construction_validates() -> None:
    with pytest.raises(ScenarioError):
        Scenario(((0, 10), (0, 10)), 0.001, 0.4, (Source((1, 1), 1, 1),), ())
    sc = Scenario([[0, 10], [0, 10]], 0, 0.4, [Source([1, 1], 1, 1)], [[2, 2]])
    assert sc.map == ((0.0, 10.0), (0.0, 10.0)) and sc.robot_starts == ((2.0, 2.0),)
    hash(sc)


# --- generator -------------------------------------------------------------


def test_generator_reproducible_and_valid() -> None:
    a = random_scenario(6, 42, n_robots=4)
    assert a == random_scenario(6, 42, n_robots=4)
    assert a != random_scenario(6, 43, n_robots=4)
    assert a.name == "random-6-s42"
    for seed in range(20):
        sc = random_scenario(5, seed, n_robots=5)
        pos = np.array([s.position for s in sc.sources])
        assert np.all((pos >= 1.5) & (pos <= 8.5))
        d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
        assert d[np.triu_indices(5, 1)].min() >= 2.0
        starts = np.array(sc.robot_starts)
        assert np.all((starts >= 0) & (starts <= 10))
        ds = np.linalg.norm(starts[:, None] - starts[None], axis=-1)
        assert ds[np.triu_indices(5, 1)].min() >= 0.5
        assert ds.max() <= 2 * 1.5 + 1e-9
        assert all(0.8 <= s.variance <= 0.97 and 1.0 <= s.weight <= 1.1 for s in sc.sources)


def test_generator_rejects_bad_arguments() -> None:
    with pytest.raises(ScenarioError):
        random_scenario(0, 1)
    with pytest.raises(ScenarioError):
        random_scenario(3, 1, n_robots=0)
    with pytest.raises(ScenarioError, match="could not place"):
        random_scenario(50, 1, min_separation=3.0)
    with pytest.raises(ScenarioError):
        random_scenario(3, 1, variance_range=(1.0, 0.5))


# --- detector and ground truth ------------------------------------------------


def test_detect() -> None:
    src = [Source((0.0, 0.0), 1, 1), Source((1.0, 0.0), 1, 1)]
    assert detect(src, (0.1, 0.1), 0.4) == 0
    assert detect(src, (0.4, 0.0), 0.4) == 0  # boundary counts
    assert detect(src, (0.0, 0.5), 0.4) is None
    assert detect(src, (0.6, 0.0), 0.45) == 1  # both within radius: nearest wins
    assert detect(src, (0.5, 3.0), 0.4) is None


def test_ground_truth() -> None:
    sc = paper_trial("paper3", 0)
    model = GroundTruth(sc, seed=5)
    p = (2.2, 6.1)
    s = sc.sources[0]
    exact = s.weight * multivariate_normal(s.position, s.variance * np.eye(2)).pdf(p)
    exact += sum(
        t.weight * multivariate_normal(t.position, t.variance * np.eye(2)).pdf(p)
        for t in sc.sources[1:]
    )
    assert model.measure(p, 1, 2) == pytest.approx(exact + measurement_noise(5, 1, 2, 0.001))
    assert model.detect((2.1, 6.0)) == (0, (2.0, 6.0))
    assert model.detect((5.0, 5.0)) is None
    assert model.n_sources == 3
    assert model.all_found([2, 0, 1, 1]) and not model.all_found([0, 1])


# --- the physical world: what the field refuses ------------------------------------------
