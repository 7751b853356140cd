"""The standard ROS 2 messages a dias robot reads and writes, built and read in one place.

A pose is read from ``geometry_msgs/PoseStamped``, ``geometry_msgs/PoseWithCovarianceStamped``
(AMCL's) or ``nav_msgs/Odometry`` (which also gives the velocity); a reading from
``std_msgs/Float64`` or ``Float32``.  Everything is a rosbags message (:mod:`swarm.ros2.wire`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm.ros2 import wire

POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
POSE_COVARIANCE = "geometry_msgs/msg/PoseWithCovarianceStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
FLOAT64 = "std_msgs/msg/Float64"
FLOAT32 = "std_msgs/msg/Float32"
POSE_TYPES = (ODOMETRY, POSE_STAMPED, POSE_COVARIANCE)
READING_TYPES = (FLOAT64, FLOAT32)
VELOCITY_TYPES = (TWIST, TWIST_STAMPED)


@dataclass(frozen=True)
class Pose:
    """Where a robot is, in metres and radians, and (from odometry) how it moves in the
    world frame, m/s (None when its message says nothing of it)."""

    x: float
    y: float
    yaw: float
    velocity: tuple[float, float] | None = None
    stamp_ns: int = 0

    def finite(self) -> bool:
        v = self.velocity or (0.0, 0.0)
        return all(math.isfinite(c) for c in (self.x, self.y, self.yaw, *v))


def _m(ros_type: str, **fields: Any) -> Any:
    return wire.message(ros_type, **fields)


def stamp(ns: int) -> Any:
    return _m("builtin_interfaces/msg/Time", sec=ns // 10**9, nanosec=ns % 10**9)


def header(ns: int, frame: str) -> Any:
    return _m("std_msgs/msg/Header", stamp=stamp(ns), frame_id=frame)


def point(x: float, y: float, z: float = 0.0) -> Any:
    return _m("geometry_msgs/msg/Point", x=float(x), y=float(y), z=float(z))


def vector(x: float, y: float, z: float = 0.0) -> Any:
    return _m("geometry_msgs/msg/Vector3", x=float(x), y=float(y), z=float(z))


def pose(x: float, y: float, yaw: float = 0.0) -> Any:
    q = _m("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
    return _m("geometry_msgs/msg/Pose", position=point(x, y), orientation=q)


def pose_stamped(x: float, y: float, yaw: float, ns: int, frame: str) -> Any:
    return _m(POSE_STAMPED, header=header(ns, frame), pose=pose(x, y, yaw))


def twist(vx: float, vy: float, wz: float) -> Any:
    return _m(TWIST, linear=vector(vx, vy), angular=vector(0.0, 0.0, wz))


def velocity(ros_type: str, vx: float, vy: float, wz: float, ns: int, frame: str) -> Any:
    """A velocity command in the robot's own frame, as ``ros_type`` (Twist or TwistStamped)."""
    if ros_type == TWIST:
        return twist(vx, vy, wz)
    return _m(TWIST_STAMPED, header=header(ns, frame), twist=twist(vx, vy, wz))


def odometry(pose_now: Pose, speed: tuple[float, float], turn: float, frame: str, child: str):
    """Odometry at ``pose_now``, moving at ``speed`` (the robot's own frame, m/s) turning at
    ``turn`` rad/s; no covariance given (zeros)."""
    covariance = np.zeros(36)
    return _m(
        ODOMETRY,
        header=header(pose_now.stamp_ns, frame),
        child_frame_id=child,
        pose=_m(
            "geometry_msgs/msg/PoseWithCovariance",
            pose=pose(pose_now.x, pose_now.y, pose_now.yaw),
            covariance=covariance,
        ),
        twist=_m(
            "geometry_msgs/msg/TwistWithCovariance",
            twist=twist(speed[0], speed[1], turn),
            covariance=covariance.copy(),
        ),
    )


def scalar(ros_type: str, value: float) -> Any:
    return _m(ros_type, data=float(value))


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _ns(h: Any) -> int:
    return int(h.stamp.sec) * 10**9 + int(h.stamp.nanosec)


def read_pose(ros_type: str, msg: Any) -> Pose:
    """The pose a pose message says (odometry's twist, in the robot's frame, is turned into
    the world frame)."""
    if ros_type == POSE_STAMPED:
        p = msg.pose
    elif ros_type in (POSE_COVARIANCE, ODOMETRY):
        p = msg.pose.pose
    else:
        raise ValueError(f"not a pose type: {ros_type}")
    yaw = _yaw(p.orientation)
    moving = None
    if ros_type == ODOMETRY:
        t = msg.twist.twist.linear
        c, s = math.cos(yaw), math.sin(yaw)
        moving = (c * t.x - s * t.y, s * t.x + c * t.y)
    return Pose(float(p.position.x), float(p.position.y), yaw, moving, _ns(msg.header))


def read_velocity(ros_type: str, msg: Any) -> tuple[float, float, float]:
    """(forward, leftward, turn) of a velocity command, in the robot's frame."""
    t = msg if ros_type == TWIST else msg.twist
    return float(t.linear.x), float(t.linear.y), float(t.angular.z)


def read_scalar(ros_type: str, msg: Any) -> float:
    if ros_type not in READING_TYPES:
        raise ValueError(f"not a reading type: {ros_type}")
    return float(msg.data)
