"""A robot's ROS 2 topics answer to that robot's certificate only: with mutual TLS, a
simulated ROS 2 robot obeys commands from a session holding its own key, and drops those
from another robot's certificate, even one whose session has no access rules of its own;
absurd commands from its own key (a broken body) are dropped too."""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import time

import pytest
import zenoh
from procs import BIN, ENV

from swarm.net import zsecurity
from swarm.net.zsession import make_config
from swarm.ports import free_port
from swarm.ros2 import messages as rm
from swarm.ros2.node import RosNode


def _client(endpoint: str, certs, identity: str) -> zenoh.Session:
    """A client with ``identity``'s certificate and no access rules (it may send anything)."""
    config = make_config((), [endpoint], mode="client")
    config.insert_json5("transport/link/tls", json.dumps(zsecurity.tls_link(certs, identity)))
    return zenoh.open(config)


@pytest.mark.processes
def test_only_robot_0s_certificate_commands_robot_0(tmp_path) -> None:
    certs = tmp_path / "certs"
    subprocess.run([str(BIN / "dias-certs"), str(certs), "--robots", "2"], check=True,
                   capture_output=True, env=ENV)  # fmt: skip
    endpoint = f"tls/127.0.0.1:{free_port()}"
    robot = subprocess.Popen(
        [str(BIN / "dias-ros2-robot"), "--id", "0", "--run", "acl", "--set", "paper3",
         "--listen", endpoint, "--certs", str(certs), "--field-timeout", "0.05"],
        env=ENV, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    sessions = []
    try:
        time.sleep(1.5)
        for identity, commands in (("robot-1", 5), ("robot-0", 3)):
            session = _client(endpoint, certs, identity)
            sessions.append(session)
            node = RosNode(session, 0, "probe", "/robot_0")
            pub = node.publisher("cmd_vel", rm.TWIST)
            time.sleep(0.5)
            absurd = [rm.twist(0.0, 0.0, 1e308), rm.twist(math.nan, 0.0, 0.0)]
            for message in [*(absurd if identity == "robot-0" else []),
                            *[rm.twist(0.1, 0.0, 0.0)] * commands]:  # fmt: skip
                pub.put(rm.TWIST, message)
                time.sleep(0.1)
            time.sleep(0.5)
            # the premise: each session really sent them (nothing of its own held them)
            assert node.counts.published == commands + 2 * (identity == "robot-0")
    finally:
        for session in sessions:
            session.close()
        robot.send_signal(signal.SIGTERM)
        _, err = robot.communicate(timeout=30)
    steps = int(re.search(r"stopped after (\d+) steps", err).group(1))
    assert steps == 3, err  # robot-0's three commands, none of robot-1's five
    # robot 0's own two absurd commands (a broken body) were dropped, not stepped
    assert "dropped 2 commands" in err, err
