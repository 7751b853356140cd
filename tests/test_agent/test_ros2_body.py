"""The ros2 body (agent/bodies/ros2.py) driving simulated ROS 2 robots (dias-ros2-robot):
deploy/local.sh --body ros2 runs a whole swarm over rmw_zenoh's wire format with mutual
TLS, and on holonomic robots without lag it is the simulation's run."""

from __future__ import annotations

import json
import math
import re
import subprocess

import pytest
from procs import ENV, local_cmd

from dias.sim import simulate
from fieldsim import paper_trial


@pytest.mark.processes
def test_local_sh_body_ros2_drives_simulated_ros2_robots_to_the_simulations_run(tmp_path) -> None:
    """Three agents drive three holonomic ROS 2 robots (sensor without lag) over mutual
    TLS: every source is found, result.json is written, and finds and iterations are
    dias-sim's; positions agree to far below a millimetre (a pose travels in metres, the
    model plans on the unit square: the round trip costs the last bits)."""
    out = tmp_path / "ros2"
    proc = subprocess.run(
        local_cmd("--body", "ros2", "--out", str(out), "--quiet", "--no-figure"),
        capture_output=True, text=True, timeout=300, env=ENV,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    result = json.loads((out / "result.json").read_text())
    # the premises: the run was secure, and every robot moved as a ROS 2 robot, step by step
    assert (out / "certs" / "ca.pem").exists()
    for i in range(3):
        robot = (out / "logs" / f"ros2-robot-{i}.log").read_text()
        steps = int(re.search(r"stopped after (\d+) steps", robot).group(1))
        assert steps == result["iterations"], robot
        agent = (out / "logs" / f"agent-{i}.log").read_text()
        assert "0 without an attachment, 0 undecodable" in agent, agent
        assert "0 iterations without a fresh report" in agent, agent
    assert result["all_found"]
    sim = simulate(paper_trial("paper3", 0))
    assert result["iterations"] == sim["iterations"]
    assert [(s["id"], s["found_at"]) for s in result["sources"]] == [
        (s["id"], s["found_at"]) for s in sim["sources"]
    ]
    gap = max(
        math.dist(p, q)
        for a, b in zip(result["trajectories"], sim["trajectories"], strict=True)
        for p, q in zip(a, b, strict=True)
    )
    assert 0 < gap < 1e-6  # not bit for bit (the premise of the tolerance), yet the same run


def test_the_ros2_body_is_chosen_by_name_and_its_options_are_checked() -> None:
    """--body ros2 adds its options to --help; a bad topic or namespace is one line, exit 2."""
    from agent.process import main

    assert main(["--body", "ros2", "--help"]) == 0
    for bad in (["--ros-namespace", "/robot {id}"], ["--ros-pose", "odom/"],
                ["--ros-pose-type", "std_msgs/msg/String"], ["--ros-domain", "300"]):  # fmt: skip
        proc = subprocess.run(
            ["dias-agent", "--id", "0", "--run", "x", "--body", "ros2", *bad, "--check"],
            capture_output=True, text=True, timeout=60, env=ENV,
        )  # fmt: skip
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1, (bad, proc.stderr)
