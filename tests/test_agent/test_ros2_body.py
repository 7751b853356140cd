"""The ros2 body (agent/bodies/ros2.py) driving simulated ROS 2 robots (dias-ros2-robot):
deploy/local.sh --body ros2 runs a whole swarm over rmw_zenoh's wire format with mutual
TLS, and on holonomic robots without lag it is the simulation's run."""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
from dataclasses import fields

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


@pytest.mark.processes
def test_robots_on_their_own_clocks_find_every_source_from_measurements(tmp_path) -> None:
    """Real robots run on their own clocks: the ROS 2 robots step every 0.2 s whatever the
    agents do (--clock wall), the agents take the latest pose and a fresh reading each
    0.2 s period (--ros-sync latest), and sources are confirmed from measurements alone.
    Every source is found, and no declaration is false."""
    out = tmp_path / "wall"
    agent = "--ros-sync latest --ros-step 0.2"
    proc = subprocess.run(
        local_cmd("--body", "ros2", "-p", "confirm=measured", "--period", "0.2",
                  "--ros-robot", "--clock wall --step 0.2", "--robot", "0", agent,
                  "--robot", "1", agent, "--robot", "2", agent, "--out", str(out),
                  "--quiet", "--no-figure"),
        capture_output=True, text=True, timeout=600, env=ENV,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["all_found"], result["sources"]
    assert result["declarations"]["false"] == 0, result["declarations"]
    # the premise: each robot kept its own time (it stepped on, not once per iteration)
    for i in range(3):
        robot = (out / "logs" / f"ros2-robot-{i}.log").read_text()
        steps = int(re.search(r"stopped after (\d+) steps", robot).group(1))
        assert steps != result["iterations_run"], robot


def test_a_robot_on_its_own_clock_cannot_ask_the_field_to_detect() -> None:
    """--ros-sync latest with the field's detection is refused before the run: the robot's
    clock, not the swarm's, times its measurements (one line, exit 2)."""
    from agent.bodies.ros2 import Options, open_body
    from agent.settings import Settings

    options = Options(sync="latest")
    args = argparse.Namespace(
        **{f"ros_{f.name}": getattr(options, f.name) for f in fields(options)}
    )
    with pytest.raises(ValueError, match="confirm=measured"):
        open_body(args, 0, (1.0, 1.0), None, None, Settings())


class _Publisher:
    def __init__(self) -> None:
        self.sent: list = []

    def put(self, ros_type, message, time_ns=None) -> None:
        self.sent.append((ros_type, message))


class _Node:
    """A stand-in for a RosNode: what the body publishes, kept by topic."""

    def __init__(self) -> None:
        self.publishers: dict[str, _Publisher] = {}

    def subscribe(self, *args, **kwargs) -> None:
        pass

    def publisher(self, topic, ros_type, qos=None) -> _Publisher:
        return self.publishers.setdefault(topic, _Publisher())


def test_a_robot_on_its_own_clock_told_to_hold_is_sent_a_stop() -> None:
    """A real robot keeps its last velocity until told otherwise: a hold sends it a zero
    velocity (no turn either, with no heading to turn to), and a move the model's."""
    import asyncio

    import numpy as np

    from agent.bodies.ros2 import Options, Ros2Body
    from agent.estimate.grid import Grid
    from swarm.ros2 import messages as rm

    async def run() -> list:
        node = _Node()
        body = Ros2Body(0, (5.0, 5.0), Grid(((0.0, 10.0), (0.0, 10.0))), node, None,
                        Options(sync="latest", drive="unicycle"), 1.0)  # fmt: skip
        body._pose = rm.Pose(5.0, 5.0, 1.0)  # facing 1 rad
        await body.move(np.array([1.0, 0.0]), None)  # speeds up along +x
        body.hold()
        return [rm.read_velocity(t, m) for t, m in node.publishers["cmd_vel"].sent]

    moving, stopped = asyncio.run(run())
    assert moving[0] > 0 and moving[2] == pytest.approx(-1.0)  # ahead, turning to face +x
    assert stopped == (0.0, 0.0, 0.0)
