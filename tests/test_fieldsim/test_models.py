"""The field-model seam: a model from outside the package is one file plus one line.

``tests/examples/cone_field.py`` is the whole cone model; the line below that
registers it is all the wiring.  The references are computed here, from the
closed forms, independently of fieldsim.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from importlib.metadata import EntryPoint
from pathlib import Path

import numpy as np
import pytest
from examples.cone_field import CONE, Cone
from paths import EXAMPLES, ROOT
from scipy.stats import multivariate_normal

from dias.sim import simulate
from fieldsim import GroundTruth, Scenario, ScenarioError, detect, measurement_noise, models
from fieldsim.models import register

register(CONE)

DOC = ROOT / "docs" / "plugins.md"
CONES = [([2.5, 6.5], 0.25, 2.5), ([7.5, 7.0], 0.2, 2.0), ([7.5, 2.5], 0.25, 3.0)]


def _cone_dict(**change) -> dict:
    return {
        "map": [[0, 10], [0, 10]],
        "noise_std": 0.001,
        "found_radius": 0.4,
        "model": "cone",
        "sources": [{"position": p, "height": h, "radius": r} for p, h, r in CONES],
        "robot_starts": [[1.0, 2.0], [2.0, 2.0], [3.0, 1.0]],
        "name": "cones",
        **change,
    }


def _cone_value(q) -> float:
    return sum(
        h * max(0.0, 1.0 - float(np.hypot(q[0] - p[0], q[1] - p[1])) / r) for p, h, r in CONES
    )


def test_a_cone_file_loads_and_evaluates_to_the_closed_form(tmp_path) -> None:
    path = tmp_path / "cones.json"
    path.write_text(json.dumps(_cone_dict()))
    sc = Scenario.load(path)
    assert sc.model == "cone" and sc.field_model is CONE
    assert sc.sources[0] == Cone((2.5, 6.5), 0.25, 2.5)
    points = [(2.5, 6.5), (3.5, 6.5), (7.5, 5.0), (5.0, 5.0), (0.0, 0.0), (7.5, 4.0)]
    phi = sc.field()
    got = phi(np.array(points))
    np.testing.assert_allclose(got, [_cone_value(q) for q in points], rtol=1e-12, atol=1e-15)
    assert got[0] == pytest.approx(0.25) and got[1] == pytest.approx(0.25 * 0.6)
    assert got[4] == 0.0  # outside every cone
    assert phi(np.zeros((4, 5, 2))).shape == (4, 5) and np.ndim(phi([2.5, 6.5])) == 0
    # a saved cone scenario names its model and keys, and reads back equal
    assert sc.to_dict()["model"] == "cone"
    assert sc.to_dict()["sources"][1] == {"position": [7.5, 7.0], "height": 0.2, "radius": 2.0}
    sc.save(path)
    assert Scenario.load(path) == sc
    # the ground truth of a run: the cone value plus the keyed noise, detection by position
    truth = GroundTruth(sc, seed=3)
    q = (3.0, 6.0)
    assert truth.measure(q, 2, 7) == _cone_value(q) + measurement_noise(3, 2, 7, 0.001)
    assert truth.detect((7.6, 2.3)) == (2, (7.5, 2.5))
    assert truth.detect((5.0, 5.0)) is None
    assert sc.with_robots(2).field_model is CONE


@pytest.mark.parametrize(
    "change, message",
    [
        (
            {"model": "plume"},
            "unknown field model 'plume'; known models: 'cone', 'gaussian'",
        ),
        ({"model": ["cone"]}, "'model' must be the name of a field model, got ['cone']"),
        (
            {"sources": [{"position": [2, 6], "height": 1, "variance": 1}]},
            "source 0 has unknown key(s) 'variance'; expected 'position', 'height', 'radius'",
        ),
        (
            {"sources": [{"position": [2, 6], "height": 1}]},
            "source 0 is missing key(s) 'radius'",
        ),
        (
            {"sources": [{"position": [2, 6], "height": 1, "radius": -2}]},
            "source 0 radius must be > 0, got -2",
        ),
        (
            {"sources": [{"position": [12, 6], "height": 1, "radius": 2}]},
            "source 0 (12, 6) is off the map [0, 10] x [0, 10]",
        ),
        ({"sources": [[2, 6]]}, "source 0 must be an object with position, height, radius"),
    ],
)
def test_bad_models_and_cone_keys_are_one_line_errors(change, message) -> None:
    with pytest.raises(ScenarioError) as exc:
        Scenario.from_dict(_cone_dict(**change), origin="scenario file c.json")
    assert str(exc.value) == f"scenario file c.json: {message}"


def test_dias_finds_every_cone() -> None:
    r = simulate(Scenario.from_dict(_cone_dict()), max_iters=150)
    assert r["all_found"], [s["found_at"] for s in r["sources"]]
    assert [s["position"] for s in r["sources"]] == [p for p, _, _ in CONES]
    assert r["scenario"]["model"] == "cone"


def test_a_file_without_model_is_the_gaussian_field_as_before(tmp_path) -> None:
    old = {  # the README's example, written before field models existed
        "map": [[0, 10], [0, 10]],
        "noise_std": 0.001,
        "found_radius": 0.4,
        "sources": [
            {"position": [2, 6], "variance": 0.8, "weight": 1.0},
            {"position": [8, 7], "variance": 0.9, "weight": 1.05},
        ],
        "robot_starts": [[1, 2], [2, 2], [3, 1]],
    }
    path = tmp_path / "old.json"
    path.write_text(json.dumps(old))
    sc = Scenario.load(path)
    assert sc.model == "gaussian"
    assert Scenario.from_dict({**old, "model": "gaussian"}, default_name="old") == sc
    pts = np.random.default_rng(1).uniform(-1, 11, size=(300, 2))
    expected = sum(
        s["weight"] * multivariate_normal(s["position"], s["variance"] * np.eye(2)).pdf(pts)
        for s in old["sources"]
    )
    np.testing.assert_allclose(sc.field()(pts), expected, rtol=1e-12, atol=1e-300)
    truth = GroundTruth(sc, seed=0)
    for i in range(20):
        noise = measurement_noise(0, 1, i, 0.001)
        assert truth.measure(pts[i], 1, i) == pytest.approx(expected[i] + noise, rel=1e-12)
    assert truth.detect((2.3, 6.0)) == (0, (2.0, 6.0))
    assert truth.detect((7.75, 7.1)) == (1, (8.0, 7.0))
    assert truth.detect((5.0, 5.0)) is None and detect(sc.sources, (8.3, 7.0), 0.4) == 1
    assert sc.to_dict()["model"] == "gaussian"


@dataclass(frozen=True)
class Blob:
    centre: tuple[float, float]


def test_registration_rules_and_plug_ins(monkeypatch) -> None:
    register(CONE)  # again: a no-op
    other = models.FieldModel("cone", Cone, CONE.parse, CONE.field)
    assert other == CONE
    clash = models.FieldModel("cone", Cone, CONE.parse, lambda cones: None)
    with pytest.raises(ValueError, match="already registered as 'cone'"):
        register(clash)
    with pytest.raises(TypeError, match="'position' field"):
        models.FieldModel("blob", Blob, CONE.parse, CONE.field)
    with pytest.raises(TypeError, match="must be a dataclass"):
        models.FieldModel("blob", dict, CONE.parse, CONE.field)

    def ep(name: str, value: str) -> EntryPoint:
        return EntryPoint(name, value, models.ENTRY_POINT_GROUP)

    plume = models.FieldModel("plume", Cone, CONE.parse, CONE.field)
    monkeypatch.setitem(sys.modules, "my_plume", type(sys)("my_plume"))
    sys.modules["my_plume"].MODEL = plume
    installed = [ep("plume", "my_plume:MODEL"), ep("gaussian", "my_plume:MODEL")]
    monkeypatch.setattr(models, "entry_points", lambda group: installed)
    monkeypatch.setattr(models, "_REGISTERED", dict(models._REGISTERED))
    assert models.names() == ("cone", "gaussian", "plume")
    assert models.get("gaussian").name == "gaussian"  # a plug-in never replaces a built-in
    sc = Scenario.from_dict(_cone_dict(model="plume"))
    assert sc.field_model is plume
    installed.append(ep("broken", "no_such_module_here:MODEL"))
    with pytest.raises(ScenarioError, match=r"field model 'broken' .* failed to load"):
        Scenario.from_dict(_cone_dict(model="broken"))


@pytest.mark.processes
def test_dias_sim_reports_bad_cone_files_in_one_line(tmp_path) -> None:
    """Through the installed command, with the cone model installed as a ``dias.fields`` plug-in."""
    dist = tmp_path / "site" / "cone_plugin-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: cone-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[dias.fields]\ncone = examples.cone_field:CONE\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(dist.parent), str(EXAMPLES.parent)])}
    bad = {
        "unknown": (
            _cone_dict(model="plume"),
            "unknown field model 'plume'; known models: 'cone', 'gaussian'",
        ),
        "keys": (
            _cone_dict(sources=[{"position": [2, 6], "height": 1, "width": 2}]),
            "source 0 has unknown key(s) 'width'",
        ),
    }
    dias_sim = Path(sys.executable).parent / "dias-sim"
    for name, (d, fragment) in bad.items():
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(d))
        run = subprocess.run(
            [str(dias_sim), "--scenario", str(path), "--quiet", "--no-figure"],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
        )
        assert run.returncode == 2, run.stderr
        assert run.stderr.count("\n") == 1 and fragment in run.stderr, run.stderr


def test_the_documented_recipe_is_the_example() -> None:
    section = DOC.read_text().split("## Adding a field model", 1)[1]
    model, registration = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    ns: dict = {}
    exec(model, ns)
    doc = ns["CONE"]
    assert (doc.name, doc.source_keys) == (CONE.name, CONE.source_keys)
    cones = tuple(doc.load_source({"position": p, "height": h, "radius": r}) for p, h, r in CONES)
    pts = np.random.default_rng(2).uniform(0, 10, size=(50, 2))
    example = CONE.field(tuple(CONE.load_source(doc.source_dict(c)) for c in cones))
    np.testing.assert_array_equal(doc.field(cones)(pts), example(pts))
    assert registration.strip().splitlines()[-1] == "register(CONE)"
