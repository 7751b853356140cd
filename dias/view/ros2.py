"""The run in ROS 2 (``dias-recorder --ros2-listen ENDPOINT``): each frame the viewer
builds (dias.view.scene) is published under ``/dias``, so that rviz2 shows the swarm.

* ``/dias/markers`` (``visualization_msgs/MarkerArray``): each robot (a sphere, ns
  ``robots``), its path (a line strip, ``paths``), its Voronoi cell (points, ``cells``)
  and every declared source (a cylinder, ``sources``), in the frame ``map``;
* ``/dias/estimate`` (``nav_msgs/OccupancyGrid``): the swarm's estimate, each robot's GP
  mean in its own cell, scaled to 0-100 of the frame's largest value (-1 where no cell
  reaches).

The recorder's ROS 2 session is a router listening at ENDPOINT, as rmw_zenohd would:
ROS 2 nodes (rviz2, ``ros2 topic echo``) connect to it, and ``tcp/localhost:7447`` is where
rmw_zenoh looks by default.  In a secure run it holds the supervisor's certificate and may
publish nothing but ``/dias``.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from dias.view.draw import PALETTE
from dias.view.scene import Event, Frame, Scene, Setting
from swarm.net import pki
from swarm.net.zsession import make_config, open_session
from swarm.ros2 import messages as rm
from swarm.ros2 import wire
from swarm.ros2.node import RosNode
from swarm.ros2.options import add_domain_argument

MARKERS, ESTIMATE = "/dias/markers", "/dias/estimate"
MARKER_ARRAY, OCCUPANCY = "visualization_msgs/msg/MarkerArray", "nav_msgs/msg/OccupancyGrid"
SPHERE, CYLINDER, LINE_STRIP, POINTS = 2, 3, 4, 8  # visualization_msgs/Marker's types


class RosView:
    """An observer of the recorder's stream: publishes every completed frame."""

    def __init__(self, node: RosNode, frame: str = "map") -> None:
        self.node = node
        self.frame = frame
        self._markers = node.publisher(MARKERS, MARKER_ARRAY)
        self._estimate = node.publisher(ESTIMATE, OCCUPANCY)
        self.published = 0

    def __call__(self, scene: Scene, frames: list[Frame], events: list[Event]) -> None:
        for f in frames:
            ns = time.time_ns()
            self._markers.put(MARKER_ARRAY, markers(scene.setting, f, ns, self.frame))
            self._estimate.put(OCCUPANCY, occupancy(scene.setting, f, ns, self.frame))
            self.published += 1

    def close(self) -> None:
        self.node.close()
        self.node.session.close()


def _color(k: int, a: float = 1.0) -> Any:
    r, g, b = PALETTE[k % len(PALETTE)]
    return wire.message("std_msgs/msg/ColorRGBA", r=float(r), g=float(g), b=float(b), a=a)


def _marker(ns: int, frame: str, group: str, k: int, kind: int, **fields: Any) -> Any:
    fields.setdefault("pose", rm.pose(0.0, 0.0))
    fields.setdefault("points", [])
    return wire.message(
        "visualization_msgs/msg/Marker", header=rm.header(ns, frame), ns=group, id=k, type=kind,
        action=0, scale=fields.pop("scale"), color=fields.pop("color"),
        lifetime=wire.message("builtin_interfaces/msg/Duration", sec=0, nanosec=0),
        frame_locked=False, colors=[], texture_resource="",
        texture=wire.message(
            "sensor_msgs/msg/CompressedImage", header=rm.header(ns, frame), format="",
            data=np.zeros(0, np.uint8),
        ),
        uv_coordinates=[], text="", mesh_resource="",
        mesh_file=wire.message("visualization_msgs/msg/MeshFile", filename="",
                               data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False, **fields,
    )  # fmt: skip


def markers(setting: Setting, f: Frame, ns: int, frame: str) -> Any:
    """The robots, their paths and cells, and the declared sources of frame ``f``."""
    out = []
    points = setting.grid.points
    for r, robot in sorted(f.robots.items()):
        x, y = robot.position
        out.append(_marker(ns, frame, "robots", r, SPHERE, pose=rm.pose(x, y),
                           scale=rm.vector(0.3, 0.3, 0.3), color=_color(r)))  # fmt: skip
        trail = [rm.point(px, py) for px, py in robot.trail]
        out.append(_marker(ns, frame, "paths", r, LINE_STRIP, points=trail,
                           scale=rm.vector(0.04, 0.0, 0.0), color=_color(r)))  # fmt: skip
        cell = [rm.point(px, py) for px, py in points[f.owner == r]]
        out.append(_marker(ns, frame, "cells", r, POINTS, points=cell,
                           scale=rm.vector(0.08, 0.08, 0.0), color=_color(r, 0.35)))  # fmt: skip
    for k, (_, (_, (x, y))) in enumerate(sorted(f.declared.items())):
        out.append(_marker(ns, frame, "sources", k, CYLINDER, pose=rm.pose(x, y),
                           scale=rm.vector(0.25, 0.25, 0.6), color=_color(9)))  # fmt: skip
    return wire.message(MARKER_ARRAY, markers=out)


def occupancy(setting: Setting, f: Frame, ns: int, frame: str) -> Any:
    """The stitched estimate as an occupancy grid over the map (row-major from the origin,
    as the grid is): 0-100 of the largest value, -1 outside every reported cell."""
    grid = setting.grid
    top = float(f.mean.max())
    scaled = np.clip(f.mean / top if top > 0 else f.mean * 0, 0.0, 1.0) * 100
    image = grid.as_image(np.where(f.owner >= 0, np.rint(scaled), -1).astype(np.int8))
    (x0, x1), (y0, y1) = grid.bounds
    resolution = (x1 - x0) / (grid.size - 1)
    rows = round((y1 - y0) / resolution) + 1  # square cells: rows resampled on another map
    data = image[np.rint(np.linspace(0, grid.size - 1, rows)).astype(int)].ravel()
    info = wire.message(
        "nav_msgs/msg/MapMetaData", map_load_time=rm.stamp(ns), resolution=float(resolution),
        width=grid.size, height=rows,
        origin=rm.pose(x0 - resolution / 2, y0 - resolution / 2),  # a cell centred on each point
    )  # fmt: skip
    return wire.message(OCCUPANCY, header=rm.header(ns, frame), info=info, data=data)


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("ROS 2 (rviz2)")
    g.add_argument(
        "--ros2-listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="publish the run under /dias (MarkerArray, OccupancyGrid) as a ROS 2 router "
        "listening here, e.g. tcp/localhost:7447, where rviz2 with rmw_zenoh looks by "
        "default (docs/ros2.md)",
    )
    add_domain_argument(g, "--ros2-domain")


def open_ros_view(args: argparse.Namespace) -> RosView | None:
    """The view ``--ros2-listen`` asks for, or None."""
    if not args.ros2_listen:
        return None
    cfg = make_config(
        args.ros2_listen, (), None, certs=args.certs, identity=pki.SUPERVISOR_IDENTITY,
        run=args.run, ros=(args.ros2_domain, "/dias"), mode="router",
    )  # fmt: skip
    session = open_session(cfg)
    return RosView(RosNode(session, args.ros2_domain, "dias_view", "/dias"))
