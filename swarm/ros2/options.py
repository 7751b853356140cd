"""Command-line options shared by every ROS 2 side of dias (the ros2 body, dias-ros2-robot,
the recorder's view): names and the domain, each checked where it is parsed."""

from __future__ import annotations

import argparse
import os

from swarm.ros2.wire import check_topic

MAX_DOMAIN = 232
"""ROS 2's largest domain id."""


def topic(value: str) -> str:
    """A topic name, relative to the node's namespace or absolute (``odom``, ``/tf``)."""
    try:
        check_topic(value if value.startswith("/") else "/" + value)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return value


def namespace(value: str) -> str:
    """A namespace template: ``/robot_{id}``, ``{id}`` standing for the robot's id."""
    try:
        check_topic(value.format(id=0))
    except (ValueError, KeyError, IndexError) as e:
        raise argparse.ArgumentTypeError(f"not a namespace: {value!r} ({e})") from None
    return value


def add_domain_argument(group, flag: str = "--ros-domain") -> None:
    """The ROS domain id, by default ``$ROS_DOMAIN_ID`` (else 0), as ROS 2 nodes take it."""
    raw = os.environ.get("ROS_DOMAIN_ID", "")
    default = int(raw) if raw.isdigit() and int(raw) <= MAX_DOMAIN else 0
    group.add_argument(
        flag, type=int, choices=range(MAX_DOMAIN + 1), default=default, metavar="ID",
        help=f"the ROS domain id, 0-{MAX_DOMAIN} (default $ROS_DOMAIN_ID, else 0: {default})",
    )  # fmt: skip
