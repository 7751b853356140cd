"""swarm.ros2.wire against what it did not make: the examples of rmw_zenoh's design
document (docs/design.md at upstream/0.2.10 of ros2-gbp/rmw_zenoh-release, quoted here),
the attachment's layout written out byte by byte, and CDR decoded by pycdr2 (Cyclone DDS's
IDL, tests/ros2_types.py), a library that did not encode it."""

import pytest
from ros2_types import PoseStamped, String, rihs01

from swarm.ros2 import wire

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
"""std_msgs/msg/String's type hash, as the design document gives it."""


def test_topic_keys_are_the_design_documents() -> None:
    assert wire.type_hash("std_msgs/msg/String") == STRING_HASH
    assert rihs01(String) == STRING_HASH  # the tests' own REP 2011 hash, anchored too
    assert wire.topic_key(0, "/chatter", "std_msgs/msg/String", STRING_HASH) == (
        f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    )
    assert wire.topic_key(0, "/robot1/chatter", "std_msgs/msg/String", STRING_HASH) == (
        f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    )


def test_graph_tokens_are_the_design_documents() -> None:
    listener = wire.Node(0, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "listener")
    assert listener.token() == "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    sub = listener.entity_token(
        10, "MS", "/chatter", "std_msgs/msg/String", STRING_HASH, wire.QoS()
    )
    assert sub == (
        "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/"
        f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,"
    )
    talker = wire.Node(0, "8b20917502ee955ac4476e0266340d5c", 0, "talker")
    pub = talker.entity_token(
        10, "MP", "/chatter", "std_msgs/msg/String", STRING_HASH, wire.QoS(depth=7)
    )
    assert pub == (
        "@ros2_lv/0/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
        f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
    )
    # a namespaced node and topic: every / of a name as %
    robot = wire.Node(0, "1f", 3, "dias_agent", namespace="/robot1")
    assert robot.token() == "@ros2_lv/0/1f/3/3/NN/%/%robot1/dias_agent"
    assert wire.SENSOR_QOS.keyexpr() == "2::,5:,:,:,,"


def test_the_attachment_is_sequence_time_and_gid_in_33_bytes() -> None:
    gid = bytes(range(16))
    data = wire.attachment(5, 1_700_000_000_000_000_000, gid)
    layout = (
        (5).to_bytes(8, "little", signed=True)
        + (1_700_000_000_000_000_000).to_bytes(8, "little", signed=True)
        + bytes([16])  # the GID's length, then the GID
        + gid
    )
    assert data == layout and len(data) == 33
    assert wire.read_attachment(data) == (5, 1_700_000_000_000_000_000, gid)
    with pytest.raises(ValueError, match="attachment"):
        wire.read_attachment(data[:20])
    with pytest.raises(ValueError, match="16 bytes"):
        wire.attachment(1, 0, b"short")


def test_cdr_decodes_with_a_library_that_did_not_encode_it() -> None:
    m = wire.message
    msg = m(
        "geometry_msgs/msg/PoseStamped",
        header=m(
            "std_msgs/msg/Header",
            stamp=m("builtin_interfaces/msg/Time", sec=1, nanosec=2),
            frame_id="map",
        ),
        pose=m(
            "geometry_msgs/msg/Pose",
            position=m("geometry_msgs/msg/Point", x=1.0, y=2.0, z=3.0),
            orientation=m("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=0.0, w=1.0),
        ),
    )
    data = wire.encode("geometry_msgs/msg/PoseStamped", msg)
    assert data[:4] == bytes([0, 1, 0, 0])  # CDR, little endian
    other = PoseStamped.deserialize(data)
    assert (other.header.stamp.sec, other.header.stamp.nanosec, other.header.frame_id) == (
        1,
        2,
        "map",
    )
    assert (other.pose.position.x, other.pose.position.y, other.pose.position.z) == (1.0, 2.0, 3.0)
    assert other.pose.orientation.w == 1.0
    back = wire.decode("geometry_msgs/msg/PoseStamped", other.serialize())
    assert back.pose.position.y == 2.0 and back.header.frame_id == "map"
    with pytest.raises(ValueError, match="not a CDR"):
        wire.decode("geometry_msgs/msg/PoseStamped", b"\x00\x01\x00\x00\x01")


@pytest.mark.parametrize("bad", ["chatter", "/robot 1/pose", "/1robot/pose", "//pose", "/pose/"])
def test_a_bad_topic_name_is_refused(bad: str) -> None:
    with pytest.raises(ValueError, match="topic name"):
        wire.topic_key(0, bad, "std_msgs/msg/String", STRING_HASH)


def test_a_bad_type_name_is_refused() -> None:
    for bad in ("std_msgs/String", "std_msgs/srv/String", "std_msgs/msg/Str ing"):
        with pytest.raises(ValueError, match="message type"):
            wire.dds_type(bad)
