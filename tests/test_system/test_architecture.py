"""The structure stays as docs/architecture.md draws it, and its seams cost what it says.

- behaviour: the golden runs (tests/golden/, made by tests/golden.py) keep their finds, modes
  and paths within the stated tolerance, and the comparison sees a changed setting;
- layering: no import cycle between the project's files, counting every import
  (lazy ones in functions and TYPE_CHECKING blocks too); no source file over 400 lines;
- change cost: a new policy is one file (tests/examples/sweep_policy.py, run here);
  a new field model and a new transport have their own tests
  (tests/test_fieldsim/test_models.py, tests/test_swarm/test_transports.py).
"""

from __future__ import annotations

import ast
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from golden import DIR, TOLERANCE_M, differences, run
from paths import ROOT

from dias.sim import simulate
from fieldsim import paper_trial

PACKAGES = ("swarm", "fieldsim", "agent", "dias")
GOLDEN = sorted(DIR.glob("*.json"))


def _golden_run(path: Path, **params: object) -> tuple[dict, dict]:
    golden = json.loads(path.read_text())
    set_name, trial = golden["scenario"].split("/trial")
    return run(golden["policy"], set_name, int(trial), golden["seed"], **params), golden


@pytest.mark.parametrize("path", GOLDEN, ids=[p.stem for p in GOLDEN])
def test_golden_runs_keep_their_finds_modes_and_paths(path: Path) -> None:
    """Iterations, finds and modes exactly, positions within TOLERANCE_M (tests/golden.py;
    the files name the machine they were made on)."""
    result, golden = _golden_run(path)
    assert differences(result, golden) == [], golden["made_on"]


def test_a_golden_comparison_fails_when_one_setting_changes() -> None:
    """The check is not blind: DIAS's LCB beta from 3 to 3.05 changes modes and moves paths
    by more than the tolerance, and each kind of departure is named."""
    result, golden = _golden_run(DIR / "dias-paper3-trial0-seed0.json", beta=3.05)
    found = differences(result, golden)
    assert any("mode first differs" in d for d in found), found
    assert any("position differs" in d for d in found), found
    assert differences(result, golden, tolerance=np.inf) != []  # modes alone are enough
    moved = json.loads(json.dumps(golden))
    moved["trajectories"][1][5][0] += 2 * TOLERANCE_M
    assert differences(_golden_run(DIR / "dias-paper3-trial0-seed0.json")[0], moved) == [
        "robot 1's position differs by 0.002 m (first by more than 0.001 m at iteration 5)"
    ]


def _modules() -> dict[str, Path]:
    """Every module of the project's packages, and the scripts in bench/, by dotted name."""
    out: dict[str, Path] = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    for path in (ROOT / "bench").glob("*.py"):
        out[f"bench.{path.stem}"] = path
    return out


def _imports(path: Path, name: str, modules: dict[str, Path]) -> set[str]:
    """The project modules ``path`` imports anywhere in it (``from a import b`` counts b
    when b is a module)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, base] if base else up)
            targets = [base, *(f"{base}.{a.name}" for a in node.names)]
        else:
            continue
        found.update(t for t in targets if t in modules and t != name)
    return found


def test_no_import_cycle_between_the_project_files() -> None:
    modules = _modules()
    graph = {name: _imports(path, name, modules) for name, path in modules.items()}
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = [*path[path.index(nxt) :], nxt]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt)
        path.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    assert len(graph) > 50 and sum(map(len, graph.values())) > 100  # the graph was read


def test_layers_only_import_downwards() -> None:
    """swarm < fieldsim < agent < dias < bench: no module imports a layer above its own."""
    order = {"swarm": 0, "fieldsim": 1, "agent": 2, "dias": 3, "bench": 4}
    modules = _modules()
    upward = [
        f"{name} -> {dep}"
        for name, path in modules.items()
        for dep in _imports(path, name, modules)
        if order[dep.split(".")[0]] > order[name.split(".")[0]]
    ]
    assert upward == []


SWARM_LAYERS = {
    "swarm.cliutil": 0,
    "swarm.runfile": 0,
    "swarm.runschema": 0,
    "swarm.ports": 0,
    "swarm.plugins": 0,
    "swarm.wire": 1,
    "swarm.ros2": 1,
    "swarm.link": 2,
    "swarm.net": 3,
    "swarm.transports": 4,
}
"""swarm's rooms, lowest first: the helpers every command uses (and the finding of parts
by name), the wire formats (dias's, and ROS 2's over Zenoh), the
receive path and Transport seam, Zenoh with its security, the transports by name."""


def _swarm_layer(name: str) -> int:
    for room, layer in SWARM_LAYERS.items():
        if name == room or name.startswith(room + "."):
            return layer
    raise AssertionError(f"{name} is in none of swarm's rooms {sorted(SWARM_LAYERS)}")


def test_swarm_rooms_only_import_downwards() -> None:
    """Every swarm module is in one of its rooms, and imports only its own room or rooms
    below it (with no cycle: the whole-project test)."""
    modules = _modules()
    inside = {n: p for n, p in modules.items() if n.startswith("swarm.")}
    assert {n.split(".")[1] for n in inside} == {r.split(".")[1] for r in SWARM_LAYERS}
    upward = [
        f"{name} -> {dep}"
        for name, path in inside.items()
        for dep in _imports(path, name, modules)
        if dep.startswith("swarm.") and _swarm_layer(dep) > _swarm_layer(name)
    ]
    assert upward == []
    # the wire format imports no other room but the helpers: a reader needs only it
    wire = {
        d for n, p in inside.items() if n.startswith("swarm.wire") for d in _imports(p, n, modules)
    }
    assert all(d.startswith(("swarm.wire", "swarm.cliutil")) for d in wire), wire


def test_no_source_file_over_400_lines() -> None:
    files = [p for p in ROOT.rglob("*.py") if ".venv" not in p.parts and "build" not in p.parts]
    long = {
        str(p.relative_to(ROOT)): n for p in files if (n := len(p.read_text().splitlines())) > 400
    }
    assert len(files) > 60 and long == {}


def _load_example(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tests" / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_a_new_policy_is_one_file_outside_the_package_tree() -> None:
    sweep = _load_example("sweep_policy")
    sc = paper_trial("paper3", 0)
    d = sc.found_radius
    r = simulate(sc, policy=lambda: sweep.SweepPolicy(n_robots=sc.n_robots), max_iters=200)
    assert r["policy"] == "sweep"
    assert r["all_found"]  # rows 0.8 m apart pass within d = 0.4 m of every point
    # independent expectation: under the authors' found rule a source is declared exactly
    # when a robot, seeking, ended a step within d of it; the sweep always seeks
    visited = np.vstack([np.array(tr[1:]) for tr in r["trajectories"]])
    for s in r["sources"]:
        near = np.hypot(*(visited - s["position"]).T).min() <= d
        assert (s["found_at"] is not None) == near, s
    # once in its strip, each robot stays there (give or take the MPC's overshoot)
    for i, tr in enumerate(r["trajectories"]):
        xs = np.array(tr[40:])[:, 0]
        assert xs.min() > i * 10 / 3 - 0.5 and xs.max() < (i + 1) * 10 / 3 + 0.5
