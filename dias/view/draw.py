"""Frames and events of a scene (dias.view.scene) as messages in Foxglove's schemas.

Every channel uses one of Foxglove's well-known schemas, encoded as protobuf by the
``foxglove-sdk`` package, so Foxglove (and any reader holding the schema records) decodes it;
``/metrics`` is JSON with a JSON Schema, for the plot panel.

==============  ======================  ==================================================
topic           schema                  what
==============  ======================  ==================================================
``/scene``      foxglove.SceneUpdate    robots, trails, targets, Voronoi cell borders,
                                        the true sources (found green, missed red), the
                                        declared ones, the map's edge and the iteration
``/poses``      foxglove.PosesInFrame   the robots' poses, in robot-id order
``/estimate``   foxglove.Grid           the swarm's estimate: each GP mean in its cell
``/truth``      foxglove.Grid           the true field (the supervisor's view)
``/log``        foxglove.Log            start, join, lost, declare, stop
``/metrics``    dias.Metrics (JSON)     iteration, WRMSE, sources found, robots, the cap
``/status``     dias.Status (JSON)      "finished", once, when the run is over
==============  ======================  ==================================================

Everything is in the frame ``map``: metres, z up, the map in the x-y plane.  A frame's
messages share one log time and go out as ``/scene``, ``/poses``, ``/estimate``,
``/truth``, ``/metrics``: the metrics last, so a viewer that has them has the whole frame.
Iterations are counted as everywhere a person reads them (docs/runtime.md): frame ``t`` of
the wire is iteration ``t + 1``, the swarm after ``t + 1`` iterations.
"""

from __future__ import annotations

import json
import math
from typing import NamedTuple

import numpy as np
from foxglove import messages as fm

from dias.mcaplog import Schema
from dias.view.scene import WARNING, Event, Frame, Setting

FRAME_ID = "map"
PROTOBUF = "protobuf"
JSON = "json"
SCENE, POSES, ESTIMATE, TRUTH, LOG, METRICS, STATUS = (
    "/scene",
    "/poses",
    "/estimate",
    "/truth",
    "/log",
    "/metrics",
    "/status",
)
METRICS_SCHEMA = Schema(
    "dias.Metrics",
    "jsonschema",
    json.dumps(
        {
            "title": "dias.Metrics",
            "type": "object",
            "properties": {
                "iteration": {"type": "integer"},
                "wrmse": {"type": "number"},
                "found": {"type": "integer"},
                "sources": {"type": "integer"},
                "robots": {"type": "integer"},
                "max_iters": {"type": "integer"},
            },
            "required": ["iteration", "wrmse", "found", "sources", "robots", "max_iters"],
        }
    ).encode(),
)
STATUS_SCHEMA = Schema(
    "dias.Status",
    "jsonschema",
    json.dumps(
        {
            "title": "dias.Status",
            "type": "object",
            "properties": {"state": {"enum": ["finished"]}, "iterations": {"type": "integer"}},
            "required": ["state", "iterations"],
        }
    ).encode(),
)
PALETTE = (  # matplotlib's tab10, so robots look as they do in run.png
    (0.12, 0.47, 0.71),
    (1.00, 0.50, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.40, 0.74),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
    (0.50, 0.50, 0.50),
    (0.74, 0.74, 0.13),
    (0.09, 0.75, 0.81),
)


class Packet(NamedTuple):
    """One message for a sink (a recording or the live server)."""

    topic: str
    encoding: str
    schema: Schema
    data: bytes


_SCHEMAS: dict[type, Schema] = {}


def _packet(topic: str, msg: fm.SceneUpdate | fm.PosesInFrame | fm.Grid | fm.Log) -> Packet:
    schema = _SCHEMAS.get(type(msg))
    if schema is None:
        s = type(msg).get_schema()
        schema = _SCHEMAS[type(msg)] = Schema(s.name, s.encoding, bytes(s.data))
    return Packet(topic, PROTOBUF, schema, msg.encode())


def _stamp(ns: int) -> fm.Timestamp:
    return fm.Timestamp(ns // 10**9, ns % 10**9)


def _color(rgb: tuple[float, float, float], a: float = 1.0) -> fm.Color:
    return fm.Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


def _pose(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> fm.Pose:
    q = fm.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
    return fm.Pose(position=fm.Vector3(x=x, y=y, z=z), orientation=q)


def _points(xy: np.ndarray | list, z: float = 0.0) -> list[fm.Point3]:
    return [fm.Point3(x=float(x), y=float(y), z=z) for x, y in xy]


def frame_packets(s: Setting, f: Frame, ns: int) -> list[Packet]:
    """The messages that show frame ``f``, stamped ``ns``."""
    stamp = _stamp(ns)
    poses = [_pose(*r.position, yaw=r.heading) for _, r in sorted(f.robots.items())]
    found = sum(1 for i in range(len(s.scenario.sources)) if i in f.declared)
    metrics = {
        "iteration": f.t + 1,
        "wrmse": f.wrmse,
        "found": found,
        "sources": len(s.scenario.sources),
        "robots": len(f.robots),
        "max_iters": s.inputs.max_iters,
    }
    return [
        _packet(SCENE, fm.SceneUpdate(deletions=_deletions(f, stamp), entities=_entities(s, f))),
        _packet(POSES, fm.PosesInFrame(timestamp=stamp, frame_id=FRAME_ID, poses=poses)),
        _packet(ESTIMATE, _grid(s, f.mean, stamp, z=0.0)),
        _packet(TRUTH, _grid(s, s.truth, stamp, z=-0.05)),
        Packet(METRICS, JSON, METRICS_SCHEMA, json.dumps(metrics).encode()),
    ]


def finished_packet(iterations: int) -> Packet:
    """The run is over after ``iterations`` iterations (a viewer stops waiting for more)."""
    body = {"state": "finished", "iterations": iterations}
    return Packet(STATUS, JSON, STATUS_SCHEMA, json.dumps(body).encode())


def channels() -> list[Packet]:
    """One empty packet per channel, so a server can advertise every channel before the
    first frame (a viewer that subscribes early then misses nothing)."""
    empty = fm.Timestamp(0, 0)
    return [
        _packet(SCENE, fm.SceneUpdate()),
        _packet(POSES, fm.PosesInFrame(timestamp=empty)),
        _packet(ESTIMATE, fm.Grid(timestamp=empty)),
        _packet(TRUTH, fm.Grid(timestamp=empty)),
        _packet(LOG, fm.Log(timestamp=empty)),
        Packet(METRICS, JSON, METRICS_SCHEMA, b"{}"),
        finished_packet(0),
    ]


def event_packet(e: Event, ns: int) -> Packet:
    """One event as a ``/log`` message."""
    level = fm.LogLevel.Warning if e.level == WARNING else fm.LogLevel.Info
    return _packet(LOG, fm.Log(timestamp=_stamp(ns), level=level, message=e.text, name=e.name))


def _deletions(f: Frame, stamp: fm.Timestamp) -> list[fm.SceneEntityDeletion]:
    return [
        fm.SceneEntityDeletion(
            timestamp=stamp, type=fm.SceneEntityDeletionType.MatchingId, id=f"robot/{r}"
        )
        for r in f.lost
    ]


def _entities(s: Setting, f: Frame) -> list[fm.SceneEntity]:
    (x0, x1), (y0, y1) = s.scenario.map
    side = max(x1 - x0, y1 - y0)
    out = [
        _entity(
            "map",
            lines=[_line([(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)], (0.6, 0.6, 0.6))],
            texts=[
                _text(
                    (x0 + x1) / 2,
                    y1 + 0.04 * side,
                    f"iteration {f.t + 1}",
                    0.04 * side,
                    (0.9, 0.9, 0.9),
                )
            ],
        ),
        _entity("cells", lines=[_borders(s, f.owner)]),
        _entity(
            "sources",
            cylinders=_sources(s, f),
            cubes=_declared(s, f),
            texts=[
                _text(p[0], p[1] - 0.04 * side, f"src {i}", 0.022 * side, (0.95, 0.95, 0.95))
                for i, (_, p) in sorted(f.declared.items())
            ],
        ),
    ]
    for r, robot in sorted(f.robots.items()):
        rgb = PALETTE[r % len(PALETTE)]
        lines = [_line(robot.trail, rgb, thickness=0.006 * side)]
        if robot.target is not None:  # a thin line to an x: the target, never a square
            (tx, ty), h = robot.target, 0.015 * side
            lines.append(_line([robot.position, robot.target], rgb, 0.003 * side, segments=True))
            cross = [(tx - h, ty - h), (tx + h, ty + h), (tx - h, ty + h), (tx + h, ty - h)]
            lines.append(_line(cross, rgb, 0.006 * side, segments=True))
        out.append(
            _entity(
                f"robot/{r}",
                spheres=[
                    fm.SpherePrimitive(
                        pose=_pose(*robot.position, z=0.02 * side, yaw=robot.heading),
                        size=fm.Vector3(x=0.04 * side, y=0.04 * side, z=0.04 * side),
                        color=_color(rgb),
                    )
                ],
                lines=lines,
                texts=[
                    _text(
                        robot.position[0],
                        robot.position[1] + 0.04 * side,
                        f"{r} {robot.mode}",
                        0.025 * side,
                        rgb,
                    )
                ],
            )
        )
    return out


def _entity(id_: str, **primitives: list) -> fm.SceneEntity:
    return fm.SceneEntity(frame_id=FRAME_ID, id=id_, **primitives)


def _line(
    xy, rgb: tuple[float, float, float], thickness: float = 0.02, segments: bool = False
) -> fm.LinePrimitive:
    kind = fm.LinePrimitiveLineType.LineList if segments else fm.LinePrimitiveLineType.LineStrip
    return fm.LinePrimitive(
        type=kind, thickness=thickness, points=_points(xy, z=0.01), color=_color(rgb)
    )


def _text(x: float, y: float, text: str, size: float, rgb) -> fm.TextPrimitive:
    return fm.TextPrimitive(
        pose=_pose(x, y, z=0.05), billboard=True, font_size=size, color=_color(rgb), text=text
    )


def _borders(s: Setting, owner: np.ndarray) -> fm.LinePrimitive:
    """The Voronoi cell borders: a segment between each two neighbouring grid points that
    belong to different robots (a LINE_LIST, two points a segment)."""
    g = s.grid
    o = owner.reshape(g.size, g.size)  # [iy, ix]
    xs, ys = g.xs, g.ys
    dx, dy = (xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2
    iy, ix = np.nonzero(o[:, 1:] != o[:, :-1])  # between ix and ix + 1
    x = (xs[ix] + xs[ix + 1]) / 2
    vertical = np.stack([np.c_[x, ys[iy] - dy], np.c_[x, ys[iy] + dy]], axis=1)
    iy, ix = np.nonzero(o[1:, :] != o[:-1, :])  # between iy and iy + 1
    y = (ys[iy] + ys[iy + 1]) / 2
    horizontal = np.stack([np.c_[xs[ix] - dx, y], np.c_[xs[ix] + dx, y]], axis=1)
    segments = np.concatenate([vertical, horizontal]).reshape(-1, 2)
    return _line(segments, (1.0, 1.0, 1.0), thickness=0.004 * max(g.extent), segments=True)


def _sources(s: Setting, f: Frame) -> list[fm.CylinderPrimitive]:
    d = 2 * s.scenario.found_radius
    return [
        fm.CylinderPrimitive(
            pose=_pose(*src.position, z=0.01),
            size=fm.Vector3(x=d, y=d, z=0.02),
            bottom_scale=1.0,
            top_scale=1.0,
            color=_color((0.2, 0.8, 0.2) if i in f.declared else (0.9, 0.2, 0.2), 0.5),
        )
        for i, src in enumerate(s.scenario.sources)
    ]


def _declared(s: Setting, f: Frame) -> list[fm.CubePrimitive]:
    side = 0.025 * max(s.grid.extent)
    return [
        fm.CubePrimitive(
            pose=_pose(*p, z=side / 2),
            size=fm.Vector3(x=side, y=side, z=side),
            color=_color(PALETTE[r % len(PALETTE)]),
        )
        for _, (r, p) in sorted(f.declared.items())
    ]


def _grid(s: Setting, values: np.ndarray, stamp: fm.Timestamp, z: float) -> fm.Grid:
    """A grid point per cell, centred on it (the grid's points include the map's edges)."""
    g = s.grid
    cx, cy = g.xs[1] - g.xs[0], g.ys[1] - g.ys[0]
    return fm.Grid(
        timestamp=stamp,
        frame_id=FRAME_ID,
        pose=_pose(g.xs[0] - cx / 2, g.ys[0] - cy / 2, z=z),
        column_count=g.size,
        cell_size=fm.Vector2(x=cx, y=cy),
        row_stride=4 * g.size,
        cell_stride=4,
        fields=[
            fm.PackedElementField(
                name="value", offset=0, type=fm.PackedElementFieldNumericType.Float32
            )
        ],
        data=np.asarray(values, dtype="<f4").tobytes(),
    )
