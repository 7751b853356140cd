"""ROS 2's wire format over Zenoh, as rmw_zenoh_cpp writes it: keys, graph tokens, QoS,
attachments and CDR payloads, in this one file (another release is one change here).

The format is that of rmw_zenoh_cpp 0.2.4-0.2.10 (ROS 2 Jazzy) and 0.6.x (Kilted), whose
wire-relevant sources are the same (``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp``,
``attachment_helpers.cpp`` and ``docs/design.md`` at the release tags
``upstream/0.2.10`` and ``upstream/0.6.7`` of ros2-gbp/rmw_zenoh-release):

* a topic's key is ``<domain>/<topic without its outer slashes>/<DDS type>/<RIHS01 hash>``,
  the DDS type written ``pkg::msg::dds_::Name_``;
* an entity's liveliness token is ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<kind>/
  <enclave>/<namespace>/<node>[/<topic>/<type>/<hash>/<qos>]``, each name with its ``/``
  written ``%`` (an empty one: ``%``);
* every sample carries an attachment, the zenoh-ext serialisation of (int64 sequence
  number from 1, int64 source time in ns, 16 bytes of publisher GID): 33 bytes.  Releases
  0.2.0-0.2.3 wrote a name before each field; they do not read this one, nor it theirs;
* the payload is CDR with its 4-byte encapsulation header.

CDR and the type hashes are rosbags' (no ROS install); zenoh-ext serialises attachments.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cache
from typing import Any

ADMIN_SPACE = "@ros2_lv"
NODE, PUBLISHER, SUBSCRIPTION = "NN", "MP", "MS"
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST = 1
DEFAULT_DEPTH = 42
"""rmw_zenoh's QoS defaults (``src/detail/qos.cpp``): a field equal to them is left empty
in a token.  Durability's default is VOLATILE since 0.2.3."""


def dds_type(ros_type: str) -> str:
    """A message type as DDS names it: ``geometry_msgs/msg/PoseStamped`` is
    ``geometry_msgs::msg::dds_::PoseStamped_``."""
    package, kind, name = _split_type(ros_type)
    return f"{package}::{kind}::dds_::{name}_"


def _split_type(ros_type: str) -> tuple[str, str, str]:
    parts = ros_type.split("/")
    if len(parts) != 3 or not all(p.isidentifier() for p in parts) or parts[1] != "msg":
        raise ValueError(f"not a ROS 2 message type (pkg/msg/Name): {ros_type!r}")
    return parts[0], parts[1], parts[2]


def check_topic(topic: str) -> str:
    """A fully qualified topic name (``/robot0/pose``: words of letters, digits and ``_``,
    not starting with a digit), or ValueError."""
    words = topic.split("/")
    if words[0] or not all(w.isidentifier() and w.isascii() for w in words[1:]):
        raise ValueError(f"not a fully qualified ROS 2 topic name: {topic!r}")
    return topic


def topic_key(domain: int, topic: str, ros_type: str, type_hash: str) -> str:
    """Where rmw_zenoh publishes ``topic``: its subscribers declare exactly this key."""
    return f"{domain}/{check_topic(topic).strip('/')}/{dds_type(ros_type)}/{type_hash}"


def mangle(name: str) -> str:
    """A name as a token writes it: every ``/`` as ``%``, an empty one as ``%``."""
    return name.replace("/", "%") or "%"


@dataclass(frozen=True)
class QoS:
    """The QoS rmw_zenoh's tokens carry (deadline, lifespan and liveliness: its defaults)."""

    reliability: int = RELIABLE
    durability: int = VOLATILE
    depth: int = 10

    def keyexpr(self) -> str:
        """``R:D:H,depth:deadline:lifespan:liveliness``, a field at the default left empty
        (``::,10:,:,:,,`` for reliable, volatile, keep last 10)."""
        r = "" if self.reliability == RELIABLE else str(self.reliability)
        d = "" if self.durability == VOLATILE else str(self.durability)
        depth = "" if self.depth == DEFAULT_DEPTH else str(self.depth)
        return f"{r}:{d}:,{depth}:,:,:,,"


DEFAULT_QOS = QoS()
"""rclcpp's default profile (reliable, volatile, keep last 10)."""
SENSOR_QOS = QoS(reliability=BEST_EFFORT, depth=5)
"""rclcpp's sensor-data profile (best effort, keep last 5)."""


@dataclass(frozen=True)
class Node:
    """A ROS 2 node as the graph sees it: its session's Zenoh id, its id in that session,
    its name, namespace and enclave."""

    domain: int
    zid: str
    node_id: int
    name: str
    namespace: str = "/"
    enclave: str = "/"

    def token(self) -> str:
        """The node's liveliness token (``ros2 node list`` reads these)."""
        return self._head(self.node_id, NODE)

    def _head(self, entity_id: int, kind: str) -> str:
        names = "/".join(mangle(n) for n in (self.enclave, self.namespace, self.name))
        return f"{ADMIN_SPACE}/{self.domain}/{self.zid}/{self.node_id}/{entity_id}/{kind}/{names}"

    def entity_token(
        self, entity_id: int, kind: str, topic: str, ros_type: str, type_hash: str, qos: QoS
    ) -> str:
        """A publisher's (``MP``) or subscription's (``MS``) liveliness token."""
        tail = f"{mangle(check_topic(topic))}/{dds_type(ros_type)}/{type_hash}/{qos.keyexpr()}"
        return f"{self._head(entity_id, kind)}/{tail}"


def gid(token: str) -> bytes:
    """16 bytes naming a publisher, stable for its token.  rmw_zenoh takes an XXH3-128 of
    the token; a receiver reads the GID only to tell publishers apart (and count their
    lost samples), so any stable 16 bytes serve, and these are SHA-256's first."""
    return hashlib.sha256(token.encode()).digest()[:16]


def attachment(sequence: int, time_ns: int, publisher: bytes) -> bytes:
    """The attachment every rmw_zenoh sample carries (a subscriber drops one without)."""
    from zenoh.ext import Int64, z_serialize

    if len(publisher) != 16:
        raise ValueError(f"a publisher GID is 16 bytes, not {len(publisher)}")
    return z_serialize((Int64(sequence), Int64(time_ns), publisher)).to_bytes()


def read_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source time in ns, publisher GID) of an attachment, or ValueError."""
    from zenoh import ZBytes
    from zenoh.ext import Int64, z_deserialize

    try:
        seq, when, who = z_deserialize(tuple[Int64, Int64, bytes], ZBytes(data))
    except Exception as e:
        raise ValueError(f"not an rmw_zenoh attachment: {e}") from None
    if len(who) != 16:
        raise ValueError(f"not an rmw_zenoh attachment: a GID of {len(who)} bytes")
    return int(seq), int(when), bytes(who)


@cache
def typestore() -> Any:
    """rosbags' message definitions of ROS 2 Jazzy (Kilted's are the same for the types
    used here: their RIHS01 hashes are equal)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def type_hash(ros_type: str) -> str:
    """``RIHS01_<sha256>`` of a message type, as rosidl computes it."""
    _split_type(ros_type)
    return typestore().hash_rihs01(ros_type)


def encode(ros_type: str, message: Any) -> bytes:
    """CDR (little endian, with its encapsulation header) of a rosbags message."""
    return bytes(typestore().serialize_cdr(message, ros_type))


def decode(ros_type: str, data: bytes) -> Any:
    """The rosbags message of CDR bytes; ValueError if they are not one."""
    try:
        return typestore().deserialize_cdr(data, ros_type)
    except Exception as e:
        raise ValueError(f"not a CDR {ros_type}: {e}") from None


def message(ros_type: str, **fields: Any) -> Any:
    """A rosbags message object of ``ros_type``."""
    return typestore().types[ros_type](**fields)
