"""A Foxglove WebSocket client written with the ``websockets`` package, for the live and
replay tests: it connects with the protocol's subprotocol, reads the server's advertised
channels, subscribes and decodes each message against the advertised schema (protobuf via
tests/foxglove_reader.message_class, JSON as is).  Nothing of dias or of foxglove-sdk."""

from __future__ import annotations

import base64
import json
import struct
import time
from collections.abc import Iterator
from typing import Any

from foxglove_reader import message_class
from websockets.exceptions import ConnectionClosed, InvalidHandshake
from websockets.sync.client import connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01


def connect_when_up(url: str, timeout: float, subprotocols: list[str]) -> Any:
    """A connection to ``url`` offering ``subprotocols``, retried until the server listens."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return connect(url, subprotocols=subprotocols, open_timeout=5, max_size=2**24)
        except (OSError, InvalidHandshake):  # not listening yet, or not answering yet
            assert time.monotonic() < deadline, f"nothing listened at {url}"
            time.sleep(0.2)


def messages(
    url: str, topics: set[str], timeout: float, subprotocols: list[str] = SUBPROTOCOLS
) -> Iterator[tuple[str, int, Any]]:
    """(topic, log time ns, decoded message) for ``topics``, as they arrive, for at most
    ``timeout`` seconds (the caller stops early by leaving the loop)."""
    deadline = time.monotonic() + timeout
    with connect_when_up(url, timeout, subprotocols) as ws:
        assert ws.subprotocol == subprotocols[0], ws.subprotocol  # the one we prefer
        info = json.loads(ws.recv(timeout=10))
        assert info["op"] == "serverInfo"
        decoders: dict[int, tuple[str, Any]] = {}  # subscription id -> (topic, decode)
        while time.monotonic() < deadline:
            try:
                frame = ws.recv(timeout=max(0.1, deadline - time.monotonic()))
            except (TimeoutError, ConnectionClosed):  # time is up, or the server is gone
                return
            if isinstance(frame, str):
                op = json.loads(frame)
                if op["op"] == "advertise":
                    wanted = [c for c in op["channels"] if c["topic"] in topics]
                    subs = []
                    for c in wanted:
                        sub = len(decoders) + 1
                        decoders[sub] = (c["topic"], _decoder(c))
                        subs.append({"id": sub, "channelId": c["id"]})
                    if subs:
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                continue
            assert frame[0] == MESSAGE_DATA, frame[:1]
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            topic, decode = decoders[sub]
            yield topic, log_time, decode(frame[13:])


def _decoder(channel: dict) -> Any:
    if channel["encoding"] == "json":
        return json.loads
    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf"
    cls = message_class(channel["schemaName"], base64.b64decode(channel["schema"]))
    return cls.FromString


def successive_poses(
    url: str, timeout: float, want: int, subprotocols: list[str] = SUBPROTOCOLS
) -> dict[int, list[tuple]]:
    """Iteration -> robot positions, read live until ``want`` successive iterations have
    poses (pairing each /poses with the /metrics of the same frame by their log time)."""
    iteration_at: dict[int, int] = {}  # log time -> iteration
    poses_at: dict[int, list[tuple]] = {}
    got: dict[int, list[tuple]] = {}
    for topic, log_time, msg in messages(url, {"/poses", "/metrics"}, timeout, subprotocols):
        if topic == "/metrics":
            iteration_at[log_time] = msg["iteration"]
        else:
            poses_at[log_time] = [(p.position.x, p.position.y) for p in msg.poses]
        for ns in set(iteration_at) & set(poses_at):
            got[iteration_at.pop(ns)] = poses_at.pop(ns)
        if _longest_run(got) >= want:
            break
    return got


def _longest_run(got: dict[int, Any]) -> int:
    best = run = 0
    for t in sorted(got):
        run = run + 1 if t - 1 in got else 1
        best = max(best, run)
    return best
