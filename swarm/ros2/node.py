"""A ROS 2 node on a Zenoh session, declared as rmw_zenoh declares one: its graph token,
and publishers and subscriptions that carry CDR with rmw_zenoh's attachment.

``ros2 node list`` and ``ros2 topic list`` read the tokens; a ROS 2 subscriber takes
the samples because their key, type hash and attachment are the ones it expects
(:mod:`swarm.ros2.wire` holds the format).  zenoh-python has no asyncio API: a
subscription's callback runs on Zenoh's thread, so it only decodes and hands on.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from swarm.ros2 import wire


@dataclass
class Counts:
    """What a node dropped, by reason (a sample without a sound attachment is dropped, as
    rmw_zenoh drops it; one that is not CDR of its topic's type too)."""

    received: int = 0
    no_attachment: int = 0
    undecodable: int = 0
    published: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def add(self, name: str) -> None:
        with self.lock:
            setattr(self, name, getattr(self, name) + 1)


class Publisher:
    """One topic's publisher: sequence numbers from 1, the source time, its GID."""

    def __init__(
        self, session: zenoh.Session, key: str, token: str, qos: wire.QoS, counts: Counts
    ) -> None:
        reliable = qos.reliability == wire.RELIABLE
        # BLOCK, unlike rmw_zenoh's DROP for keep-last: a lockstep robot waits on each step's
        # command and pose, so a sample a busy link would drop costs a whole step
        self._pub = session.declare_publisher(
            key,
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE if reliable else zenoh.Reliability.BEST_EFFORT,
            express=True,
        )
        self._token = session.liveliness().declare_token(token)
        self.key = key
        self.token = token
        self.gid = wire.gid(token)
        self._seq = itertools.count(1)
        self._counts = counts

    def put(self, ros_type: str, message: Any, time_ns: int | None = None) -> bytes:
        """Publish ``message`` (a rosbags message of ``ros_type``) with the source time
        ``time_ns`` (default now); returns its CDR bytes."""
        data = wire.encode(ros_type, message)
        when = time.time_ns() if time_ns is None else time_ns
        self._pub.put(data, attachment=wire.attachment(next(self._seq), when, self.gid))
        self._counts.add("published")
        return data

    def close(self) -> None:
        self._token.undeclare()
        self._pub.undeclare()


class RosNode:
    """A node ``name`` in ``namespace`` on ``session``, in ROS domain ``domain``."""

    def __init__(self, session: zenoh.Session, domain: int, name: str, namespace: str) -> None:
        if not 0 <= domain <= 232:
            raise ValueError(f"a ROS domain id is 0-232, not {domain}")
        self.session = session
        self._ids = itertools.count(0)  # one counter for the node and its entities, as rmw's
        self.node = wire.Node(domain, str(session.info.zid()), next(self._ids), name, namespace)
        self.counts = Counts()
        self._entities: list[Any] = [session.liveliness().declare_token(self.node.token())]

    def topic(self, name: str) -> str:
        """``name`` resolved in the node's namespace (a name starting with ``/`` as it is)."""
        if name.startswith("/"):
            return wire.check_topic(name)
        return wire.check_topic(f"{self.node.namespace.rstrip('/')}/{name}")

    def _key_and_token(
        self, kind: str, topic: str, ros_type: str, qos: wire.QoS
    ) -> tuple[str, str, str]:
        topic = self.topic(topic)
        digest = wire.type_hash(ros_type)
        key = wire.topic_key(self.node.domain, topic, ros_type, digest)
        token = self.node.entity_token(next(self._ids), kind, topic, ros_type, digest, qos)
        return topic, key, token

    def publisher(self, topic: str, ros_type: str, qos: wire.QoS = wire.DEFAULT_QOS) -> Publisher:
        _, key, token = self._key_and_token(wire.PUBLISHER, topic, ros_type, qos)
        pub = Publisher(self.session, key, token, qos, self.counts)
        self._entities.append(pub)
        return pub

    def subscribe(
        self,
        topic: str,
        ros_type: str,
        on_message: Callable[[Any, int], None],
        qos: wire.QoS = wire.DEFAULT_QOS,
    ) -> str:
        """Call ``on_message(message, source time in ns)`` on Zenoh's thread for each sound
        sample of ``topic``; returns the topic's key."""
        _, key, token = self._key_and_token(wire.SUBSCRIPTION, topic, ros_type, qos)
        counts = self.counts

        def on_sample(sample: zenoh.Sample) -> None:
            counts.add("received")
            if sample.attachment is None:
                counts.add("no_attachment")
                return
            try:
                _, when, _ = wire.read_attachment(sample.attachment.to_bytes())
            except ValueError:
                counts.add("no_attachment")
                return
            try:
                message = wire.decode(ros_type, sample.payload.to_bytes())
            except ValueError:
                counts.add("undecodable")
                return
            on_message(message, when)

        self._entities.append(self.session.declare_subscriber(key, on_sample))
        self._entities.append(self.session.liveliness().declare_token(token))
        return key

    def close(self) -> None:
        """Undeclare everything (the graph sees the node go); the session stays open."""
        for entity in reversed(self._entities):
            if isinstance(entity, Publisher):
                entity.close()
            else:
                entity.undeclare()
        self._entities.clear()
