"""The viewer's channels in a recording, read back by a second reader (tests/foxglove_reader):
Foxglove's schemas, every message decoding against the schema record in the file, and
contents that agree with what dias-sim scored from the same run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from foxglove_reader import decode_viewer_channels
from paths import ROOT

from agent.estimate.grid import Grid
from dias.cli import sim_main
from fieldsim import paper_trial

FOXGLOVE = {
    "/scene": "foxglove.SceneUpdate",
    "/poses": "foxglove.PosesInFrame",
    "/estimate": "foxglove.Grid",
    "/truth": "foxglove.Grid",
    "/log": "foxglove.Log",
}


@pytest.fixture(scope="module")
def paper3(tmp_path_factory) -> tuple[dict, dict[str, str], dict[str, list]]:
    """dias-sim on paper3 trial 0 with --record: its result and the decoded channels."""
    out = tmp_path_factory.mktemp("view")
    argv = ["--out", str(out), "--record", str(out / "run.mcap"), "--quiet", "--no-figure"]
    assert sim_main(argv) == 0
    result = json.loads((out / "result.json").read_text())
    return (result, *decode_viewer_channels(out / "run.mcap"))


def test_the_channels_use_foxglove_schemas_and_every_message_decodes(paper3) -> None:
    result, schemas, messages = paper3
    assert {t: s for t, s in schemas.items() if t in FOXGLOVE} == FOXGLOVE
    assert schemas["/metrics"] == "dias.Metrics"
    frames = result["iterations_run"]
    for topic in ("/scene", "/poses", "/estimate", "/truth", "/metrics"):
        assert len(messages[topic]) == frames, topic


def test_poses_are_the_scored_trajectories(paper3) -> None:
    result, _, messages = paper3
    for t, msg in enumerate(messages["/poses"]):
        assert msg.frame_id == "map"
        got = [(p.position.x, p.position.y) for p in msg.poses]
        assert got == [tuple(tr[t + 1]) for tr in result["trajectories"]]
        for p in msg.poses:  # a rotation about z: a unit quaternion
            q = p.orientation
            assert abs(q.x) + abs(q.y) == 0 and abs(q.z**2 + q.w**2 - 1) < 1e-12


def test_metrics_carry_the_scored_wrmse_and_the_found_count(paper3) -> None:
    result, _, messages = paper3
    # iterations counted from 1, as in result.json
    assert [m["iteration"] for m in messages["/metrics"]] == list(
        range(1, len(result["wrmse"]) + 1)
    )
    assert [m["wrmse"] for m in messages["/metrics"]] == result["wrmse"]
    found_at = [s["found_at"] for s in result["sources"]]  # 1-based iteration counts
    for m in messages["/metrics"]:
        assert m["found"] == sum(f is not None and f <= m["iteration"] for f in found_at)


def test_the_truth_grid_is_the_field_on_the_grid(paper3) -> None:
    _, _, messages = paper3
    scenario = paper_trial("paper3", 0)
    grid = Grid(scenario.map, 50)
    g = messages["/truth"][0]
    assert g.column_count == 50 and g.cell_stride == 4 and g.row_stride == 200
    assert [(f.name, f.offset, f.type) for f in g.fields] == [("value", 0, 7)]  # FLOAT32
    values = np.frombuffer(g.data, dtype="<f4")
    expected = scenario.field()(grid.points)
    assert np.allclose(values, expected, rtol=1e-6, atol=1e-6)
    # cells centred on the grid points: the first centre is the map's corner
    assert abs(g.pose.position.x + g.cell_size.x / 2 - scenario.map[0][0]) < 1e-12
    est = np.frombuffer(messages["/estimate"][-1].data, dtype="<f4")
    assert est.shape == values.shape and np.abs(est - values).max() < 0.5


def test_the_scene_shows_robots_cells_and_sources_found_and_missed(paper3) -> None:
    result, _, messages = paper3
    first, last = messages["/scene"][0], messages["/scene"][-1]
    ids = [e.id for e in last.entities]
    assert ids == ["map", "cells", "sources", "robot/0", "robot/1", "robot/2"]
    cells = next(e for e in last.entities if e.id == "cells").lines[0]
    assert cells.type == 2 and len(cells.points) > 0 and len(cells.points) % 2 == 0  # LINE_LIST
    for scene, found in ((first, False), (last, True)):
        sources = next(e for e in scene.entities if e.id == "sources")
        xy = [(c.pose.position.x, c.pose.position.y) for c in sources.cylinders]
        assert xy == [tuple(s["position"]) for s in result["sources"]]
        green = [c.color.g > c.color.r for c in sources.cylinders]
        assert green == [found] * 3
        assert len(sources.cubes) == (3 if found else 0)  # the declared positions
    robot = next(e for e in last.entities if e.id == "robot/1")
    trail = [(p.x, p.y) for p in robot.lines[0].points]
    assert trail == [tuple(p) for p in result["trajectories"][1]]


def test_the_log_names_each_start_declaration_and_stop(paper3) -> None:
    result, _, messages = paper3
    lines = [(m.name, m.message) for m in messages["/log"]]
    for r in range(3):
        assert (f"robot {r}", "starts (dias)") in lines
        assert any(name == f"robot {r}" and text.startswith("stops") for name, text in lines)
    for s in result["sources"]:
        said = [text for _, text in lines if text.startswith(f"declares source {s['id']} ")]
        assert len(said) == 1 and said[0].endswith(f"in iteration {s['found_at']}")


def test_a_recording_with_a_lost_robot_logs_it_and_removes_it(tmp_path: Path) -> None:
    argv = ["--out", str(tmp_path), "--record", str(tmp_path / "run.mcap"), "--quiet"]
    assert sim_main([*argv, "--no-figure", "--kill", "1@10", "--max-iters", "30"]) == 0
    _, messages = decode_viewer_channels(tmp_path / "run.mcap")
    # it ran iterations 1..10 (result.json: robots_lost at 10), so 11 is the first it missed
    assert ("robot 1", "lost: no estimate for iteration 11") in [
        (m.name, m.message) for m in messages["/log"]
    ]
    counts = [len(m.poses) for m in messages["/poses"]]
    assert counts[:10] == [3] * 10 and set(counts[10:]) == {2}
    deleted = [d.id for m in messages["/scene"] for d in m.deletions]
    assert deleted == ["robot/1"]


def test_the_layout_in_docs_is_the_one_the_code_builds() -> None:
    from dias.view.layout import layout

    path = ROOT / "docs" / "foxglove-layout.json"
    assert path.read_text() == layout() + "\n", "python -m dias.view.layout > " + str(path)
    panels = json.dumps(json.loads(path.read_text()))
    for needed in ('"ThreeDee"', '"Plot"', '"Log"', '"/metrics.wrmse"', '"/log"', '"/scene"'):
        assert needed in panels


def test_a_restarted_robot_is_logged_as_rejoining_and_comes_back(tmp_path: Path) -> None:
    argv = ["--out", str(tmp_path), "--record", str(tmp_path / "run.mcap"), "--quiet"]
    failures = ["--kill", "1@10", "--restart", "1@20", "--max-iters", "40", "--no-figure"]
    assert sim_main([*argv, *failures]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    at = result["robots_rejoined"][0]["at"]  # 25: the restart's iteration + the join's lead
    _, messages = decode_viewer_channels(tmp_path / "run.mcap")
    lines = [(m.name, m.message) for m in messages["/log"]]
    assert ("robot 1", "lost: no estimate for iteration 11") in lines
    assert ("robot 1", f"rejoins at iteration {at + 1}") in lines  # after iteration `at`
    counts = {m["iteration"]: m["robots"] for m in messages["/metrics"]}
    assert [counts[k] for k in (10, 11, at, at + 1)] == [3, 2, 2, 3]
