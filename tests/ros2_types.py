"""The ROS 2 message types dias exchanges, written out for pycdr2 (Cyclone DDS's CDR) from
their .msg files (ROS 2 Jazzy), and their RIHS01 type hashes computed from these
definitions by REP 2011: what the ROS 2 tests check dias's bytes and hashes against,
independently of rosbags, which dias uses.  (No ``from __future__ import annotations``:
pycdr2 reads the field types of its dataclasses at run time.)"""

import hashlib
import json
from dataclasses import dataclass, fields

from pycdr2 import IdlStruct
from pycdr2.types import array, float32, float64, int8, int32, sequence, uint8, uint32


@dataclass
class Time(IdlStruct, typename="builtin_interfaces/msg/Time"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs/msg/Header"):
    stamp: Time
    frame_id: str


@dataclass
class Point(IdlStruct, typename="geometry_msgs/msg/Point"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs/msg/Quaternion"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs/msg/Pose"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs/msg/PoseWithCovariance"):
    pose: Pose
    covariance: array[float64, 36]


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs/msg/Vector3"):
    x: float64
    y: float64
    z: float64


@dataclass
class Twist(IdlStruct, typename="geometry_msgs/msg/Twist"):
    linear: Vector3
    angular: Vector3


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs/msg/TwistWithCovariance"):
    twist: Twist
    covariance: array[float64, 36]


@dataclass
class Odometry(IdlStruct, typename="nav_msgs/msg/Odometry"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclass
class String(IdlStruct, typename="std_msgs/msg/String"):
    data: str


@dataclass
class Float64(IdlStruct, typename="std_msgs/msg/Float64"):
    data: float64


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs/msg/PoseStamped"):
    header: Header
    pose: Pose


@dataclass
class Duration(IdlStruct, typename="builtin_interfaces/msg/Duration"):
    sec: int32
    nanosec: uint32


@dataclass
class ColorRGBA(IdlStruct, typename="std_msgs/msg/ColorRGBA"):
    r: float32
    g: float32
    b: float32
    a: float32


@dataclass
class CompressedImage(IdlStruct, typename="sensor_msgs/msg/CompressedImage"):
    header: Header
    format: str
    data: sequence[uint8]


@dataclass
class UVCoordinate(IdlStruct, typename="visualization_msgs/msg/UVCoordinate"):
    u: float32
    v: float32


@dataclass
class MeshFile(IdlStruct, typename="visualization_msgs/msg/MeshFile"):
    filename: str
    data: sequence[uint8]


@dataclass
class Marker(IdlStruct, typename="visualization_msgs/msg/Marker"):
    header: Header
    ns: str
    id: int32
    type: int32
    action: int32
    pose: Pose
    scale: Vector3
    color: ColorRGBA
    lifetime: Duration
    frame_locked: bool
    points: sequence[Point]
    colors: sequence[ColorRGBA]
    texture_resource: str
    texture: CompressedImage
    uv_coordinates: sequence[UVCoordinate]
    text: str
    mesh_resource: str
    mesh_file: MeshFile
    mesh_use_embedded_materials: bool


@dataclass
class MarkerArray(IdlStruct, typename="visualization_msgs/msg/MarkerArray"):
    markers: sequence[Marker]


@dataclass
class MapMetaData(IdlStruct, typename="nav_msgs/msg/MapMetaData"):
    map_load_time: Time
    resolution: float32
    width: uint32
    height: uint32
    origin: Pose


@dataclass
class OccupancyGrid(IdlStruct, typename="nav_msgs/msg/OccupancyGrid"):
    header: Header
    info: MapMetaData
    data: sequence[int8]


TYPES = {
    c.__idl_typename__: c
    for c in (Odometry, Float64, Twist, PoseStamped, MarkerArray, OccupancyGrid)
}
"""By ROS name (pkg/msg/Name); a key names its type pkg::msg::dds_::Name_."""

# -- RIHS01, REP 2011, from the definitions above ----------------------------------------------
FIELD_TYPE = {int8: 2, uint8: 3, int32: 6, uint32: 7, float32: 10, float64: 11, bool: 15, str: 17}
"""type_description_interfaces/msg/FieldType's ids; NESTED_TYPE is 1, a fixed array adds
48, an unbounded sequence 144."""


def _description(cls) -> dict:
    out = []
    for f in fields(cls):
        kind, capacity, nested = f.type, 0, ""
        tid, holder = 0, getattr(kind, "__metadata__", (None,))[0]
        if isinstance(holder, array | sequence):  # array[float64, 36], sequence[Point]
            tid, capacity = (48, holder.length) if isinstance(holder, array) else (144, 0)
            kind = holder.subtype
        if isinstance(kind, type) and issubclass(kind, IdlStruct):
            tid, nested = tid + 1, kind.__idl_typename__
        else:
            tid += FIELD_TYPE[kind]
        out.append({"name": f.name, "type": {"type_id": tid, "capacity": capacity,
                    "string_capacity": 0, "nested_type_name": nested}})  # fmt: skip
    return {"type_name": cls.__idl_typename__, "fields": out}


def _referenced(cls, seen: dict) -> None:
    for f in fields(cls):
        holder = getattr(f.type, "__metadata__", (None,))[0]
        kind = holder.subtype if isinstance(holder, array | sequence) else f.type
        if isinstance(kind, type) and issubclass(kind, IdlStruct):
            seen[kind.__idl_typename__] = kind
            _referenced(kind, seen)


def rihs01(cls) -> str:
    refs: dict = {}
    _referenced(cls, refs)
    doc = {
        "type_description": _description(cls),
        "referenced_type_descriptions": [_description(refs[k]) for k in sorted(refs)],
    }
    text = json.dumps(doc, separators=(", ", ": "), ensure_ascii=True)
    return "RIHS01_" + hashlib.sha256(text.encode()).hexdigest()
