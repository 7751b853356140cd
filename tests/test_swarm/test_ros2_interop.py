"""Interop of a whole ros2 run, checked by what did not write it: a Zenoh session listens to
the ROS 2 robots' networks and the recorder's ROS 2 view during deploy/local.sh --body ros2,
and

* every sample's key (the robots', the agents' and the view's ``/dias``) parses under
  rmw_zenoh's documented key grammar, its payload decodes with pycdr2 (Cyclone DDS's CDR)
  as the type the key names, and its attachment is the 33-byte layout (int64 sequence,
  int64 time, length 16, GID), read with ``struct``;
* every graph token parses under the documented token grammar, with a QoS that parses;
* every type hash in a key or token equals RIHS01 (REP 2011) computed here from the
  pycdr2 definitions, not by rosbags, which the product uses.

No ROS runs on these machines (docs/ros2.md says what that leaves untested)."""

import json
import re
import struct
import subprocess
import threading
import time

import pytest
import zenoh
from procs import ENV, local_cmd
from ros2_types import TYPES, rihs01

from swarm.net.zsession import make_config
from swarm.ports import free_port

# -- the grammar of docs/design.md (rmw_zenoh 0.2.10, 0.6.7) -----------------------------------
NAME = r"[A-Za-z_][A-Za-z0-9_]*"
HASH = r"RIHS01_[0-9a-f]{64}"
KEY = re.compile(rf"^(\d+)/((?:{NAME}/)*{NAME})/({NAME})::msg::dds_::({NAME})_/({HASH})$")
MANGLED = r"%|(?:%[A-Za-z0-9_]+)+|[A-Za-z0-9_]+"
TOKEN = re.compile(
    rf"^@ros2_lv/(\d+)/([0-9a-f]{{1,32}})/(\d+)/(\d+)/(NN|MP|MS|SS|SC)/({MANGLED})/({MANGLED})"
    rf"/({NAME})(?:/((?:%{NAME})+)/({NAME})::msg::dds_::({NAME})_/({HASH})/([^/]*))?$"
)
QOS = re.compile(r"^(\d*):(\d*):(\d*),(\d*):(\d*),(\d*):(\d*),(\d*):(\d*),(\d*),(\d*)$")


def _ros_type(package: str, name: str) -> str:
    return f"{package}/msg/{name}"


@pytest.mark.processes
def test_every_ros2_message_of_a_run_decodes_independently(tmp_path) -> None:
    out = tmp_path / "run"
    samples: list[tuple[str, bytes, bytes | None]] = []
    tokens: set[str] = set()
    lock = threading.Lock()
    view = free_port()
    run = subprocess.Popen(
        local_cmd("--body", "ros2", "--insecure", "--period", "0.2", "--out", str(out),
                  "--ros2-view", str(view), "--quiet", "--no-figure"),
        env=ENV, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    endpoints: list[str] = []
    deadline = time.monotonic() + 60
    while len(endpoints) < 3 and time.monotonic() < deadline and run.poll() is None:
        endpoints = []
        for i in range(3):
            log = out / "logs" / f"ros2-robot-{i}.log"
            m = re.search(r"listening on (\S+)", log.read_text()) if log.exists() else None
            endpoints += [m.group(1)] if m else []
        time.sleep(0.05)
    assert len(endpoints) == 3, "the ROS 2 robots did not start"
    endpoints.append(f"tcp/127.0.0.1:{view}")  # the recorder's ROS 2 view: /dias
    sessions = []
    for endpoint in endpoints:  # a client of each robot's router, which routes it all
        sessions.append(zenoh.open(make_config((), [endpoint], mode="client")))
    try:

        def on_sample(sample: zenoh.Sample) -> None:
            att = None if sample.attachment is None else sample.attachment.to_bytes()
            with lock:
                samples.append((str(sample.key_expr), sample.payload.to_bytes(), att))

        def on_token(sample: zenoh.Sample) -> None:
            with lock:
                tokens.add(str(sample.key_expr))

        declared = []
        for session in sessions:
            declared.append(session.declare_subscriber("0/**", on_sample))
            declared.append(
                session.liveliness().declare_subscriber("@ros2_lv/0/**", on_token, history=True)
            )
        _, err = run.communicate(timeout=300)
        assert run.returncode == 0, err
        for entity in declared:
            entity.undeclare()
    finally:
        for session in sessions:
            session.close()
    assert json.loads((out / "result.json").read_text())["all_found"]

    hashes = {name: rihs01(cls) for name, cls in TYPES.items()}
    seen: dict[str, int] = {}
    last_seq: dict[bytes, int] = {}
    for key, payload, att in samples:
        m = KEY.match(key)
        assert m, key
        ros_type = _ros_type(m.group(3), m.group(4))
        assert m.group(5) == hashes[ros_type], key
        decoded = TYPES[ros_type].deserialize(payload)
        assert decoded is not None and payload[:4] == b"\x00\x01\x00\x00"
        if ros_type == "nav_msgs/msg/OccupancyGrid":  # what rviz2 draws, and sound
            assert len(decoded.data) == decoded.info.width * decoded.info.height > 0
            assert all(-1 <= v <= 100 for v in decoded.data)
        if ros_type == "visualization_msgs/msg/MarkerArray":
            groups = {m.ns for m in decoded.markers}
            assert {"robots", "paths", "cells"} <= groups, groups
        assert att is not None and len(att) == 33, key
        seq, when, length, gid = struct.unpack("<qqB16s", att)
        assert length == 16 and when >= 0  # a step-clocked robot: its simulated time
        assert seq == last_seq.get(gid, seq - 1) + 1, key  # from 1, one by one, per publisher
        last_seq[gid] = seq
        topic = m.group(2).rsplit("/", 1)[1]
        seen[topic] = seen.get(topic, 0) + 1
    # the premise: the robots' reports and the agents' commands were all heard, many times
    assert set(seen) == {"odom", "gas", "cmd_vel", "goal_pose", "markers", "estimate"}, seen
    assert min(seen.values()) >= 20, seen

    kinds = {}
    for token in tokens:
        m = TOKEN.match(token)
        assert m, token
        kinds[(m.group(8), m.group(5))] = kinds.get((m.group(8), m.group(5)), 0) + 1
        if m.group(5) == "NN":
            assert token.count("/") == 8 and m.group(9) is None, token
            continue
        assert token.count("/") == 12, token
        assert QOS.match(m.group(13)), token
        assert m.group(12) == hashes[_ros_type(m.group(10), m.group(11))], token
    # three robots (odom and gas out, cmd_vel in), three agents (the other way round, and
    # goal_pose out) and the recorder's view (markers and estimate out)
    assert kinds == {("dias_robot", "NN"): 3, ("dias_robot", "MP"): 6, ("dias_robot", "MS"): 3,
                     ("dias_agent", "NN"): 3, ("dias_agent", "MP"): 6, ("dias_agent", "MS"): 6,
                     ("dias_view", "NN"): 1, ("dias_view", "MP"): 2}, kinds  # fmt: skip
