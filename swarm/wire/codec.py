"""msgpack wire format of :class:`~swarm.wire.messages.Message`.

One codec for every body (the memory bus encodes and decodes too), so the simulation exercises
exactly the bytes and validation the network sees. Floats are packed as float64, so values
round-trip bit for bit. :func:`decode` is the trust boundary: whatever the input, it returns a
validated Message or raises InvalidMessage, never anything else.
"""

from __future__ import annotations

from typing import Any

import msgpack

from swarm.wire.geometry import Bounds
from swarm.wire.messages import (
    MAX_BYTES,
    MAX_LIST,
    MAX_MESSAGE_BYTES,
    SCHEMA_VERSION,
    InvalidMessage,
    Message,
    validate,
)

_KEYS = frozenset({"v", "kind", "from", "t", "r", "to", "body"})
_LIMITS = {
    "max_str_len": 1024,
    "max_bin_len": MAX_BYTES,
    "max_array_len": MAX_LIST,
    "max_map_len": 32,
    "max_ext_len": 0,  # no ext types at all
}


def encode(msg: Message, *, bounds: Bounds | None = None, n_robots: int | None = None) -> bytes:
    """Validate (raising InvalidMessage: a sender bug should be loud) and pack ``msg``."""
    return pack_validated(validate(msg, bounds=bounds, n_robots=n_robots))


def pack_validated(m: Message) -> bytes:
    """Pack a message already returned by :func:`~swarm.wire.messages.validate` (no re-check)."""
    return msgpack.packb(
        {
            "v": SCHEMA_VERSION,
            "kind": m.kind,
            "from": m.sender,
            "t": m.t,
            "r": m.r,
            "to": m.to,
            "body": dict(m.body),
        },
        use_bin_type=True,
    )


def decode(data: bytes, *, bounds: Bounds | None = None, n_robots: int | None = None) -> Message:
    """Unpack and validate untrusted bytes; any failure raises InvalidMessage."""
    try:
        return _decode(data, bounds, n_robots)
    except InvalidMessage:
        raise
    except Exception as exc:  # hostile input may trigger anything inside msgpack
        raise InvalidMessage(f"undecodable: {type(exc).__name__}") from exc


def _decode(data: Any, bounds: Bounds | None, n_robots: int | None) -> Message:
    if not isinstance(data, bytes | bytearray | memoryview):
        raise InvalidMessage("not bytes")
    if len(data) > MAX_MESSAGE_BYTES:
        raise InvalidMessage("too large")
    obj = msgpack.unpackb(data, raw=False, use_list=True, strict_map_key=True, **_LIMITS)
    if not isinstance(obj, dict):
        raise InvalidMessage("not a map")
    if set(obj) != _KEYS:
        raise InvalidMessage("bad envelope keys")
    v = obj["v"]
    if isinstance(v, bool) or v != SCHEMA_VERSION:
        raise InvalidMessage("unsupported schema version")
    if not isinstance(obj["body"], dict):
        raise InvalidMessage("body: expected map")
    msg = Message(obj["kind"], obj["from"], obj["t"], obj["r"], obj["to"], obj["body"])
    return validate(msg, bounds=bounds, n_robots=n_robots)
