"""swarm.ros2.messages: the poses, readings and commands a dias robot exchanges, read
back as a ROS 2 node would mean them (a yaw from a quaternion, odometry's twist in the
robot's frame)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm.ros2 import messages as rm
from swarm.ros2 import wire


def test_every_pose_type_reads_back_its_place_heading_and_stamp() -> None:
    ns = 3 * 10**9 + 5
    here = rm.Pose(1.5, -2.0, math.pi / 2, stamp_ns=ns)
    odom = rm.odometry(here, (1.0, 0.0), 0.3, "map", "base_link")  # 1 m/s ahead: +y
    covariance = wire.message(
        "geometry_msgs/msg/PoseWithCovariance", pose=rm.pose(1.5, -2.0, math.pi / 2),
        covariance=np.zeros(36),
    )  # fmt: skip
    made = {
        rm.ODOMETRY: odom,
        rm.POSE_STAMPED: rm.pose_stamped(1.5, -2.0, math.pi / 2, ns, "map"),
        rm.POSE_COVARIANCE: wire.message(
            rm.POSE_COVARIANCE, header=rm.header(ns, "map"), pose=covariance
        ),
    }
    for ros_type, message in made.items():
        got = rm.read_pose(ros_type, wire.decode(ros_type, wire.encode(ros_type, message)))
        assert (got.x, got.y, got.stamp_ns) == (1.5, -2.0, ns), ros_type
        assert got.yaw == pytest.approx(math.pi / 2, abs=1e-12)
        if ros_type == rm.ODOMETRY:
            np.testing.assert_allclose(got.velocity, (0.0, 1.0), atol=1e-12)
        else:
            assert got.velocity is None  # a pose says nothing of speed


def test_readings_and_commands_read_back() -> None:
    for ros_type in rm.READING_TYPES:
        msg = wire.decode(ros_type, wire.encode(ros_type, rm.scalar(ros_type, 0.25)))
        assert rm.read_scalar(ros_type, msg) == 0.25
    for ros_type in rm.VELOCITY_TYPES:
        cmd = rm.velocity(ros_type, 0.2, -0.1, 0.5, 7, "base_link")
        back = wire.decode(ros_type, wire.encode(ros_type, cmd))
        assert rm.read_velocity(ros_type, back) == (0.2, -0.1, 0.5)
    with pytest.raises(ValueError):
        rm.read_pose("std_msgs/msg/String", None)


def test_a_pose_that_is_not_finite_is_told_apart() -> None:
    assert rm.Pose(1.0, 2.0, 0.0, (0.1, 0.0)).finite()
    assert not rm.Pose(math.nan, 2.0, 0.0).finite()
    assert not rm.Pose(1.0, 2.0, 0.0, (math.inf, 0.0)).finite()
