"""Message envelope, body schemas and validation for the swarm wire layer.

Every body (memory bus or network) goes through the same schema table so a malformed or
hostile message is rejected at the edge, before it can reach the algorithm. Validation also
*normalises* (tuples of Python floats, plain ints, bytes), so what a receiver sees does not
depend on how the sender built the message (lists, numpy arrays, numpy scalars).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np

from swarm.wire.geometry import Bounds, on_map
from swarm.wire.payloads import InvalidMessage, unpack_array

# re-exported: the wire layer's users import every message helper from here
from swarm.wire.payloads import pack_array as pack_array
from swarm.wire.payloads import pack_mask as pack_mask
from swarm.wire.payloads import unpack_mask as unpack_mask

SCHEMA_VERSION = 1

FIELD = -1  # the sender id of the field server (the simulated world answering requests)

# Message kinds.
STATE = "state"
SAMPLES = "samples"
CONSENSUS = "consensus"
SOURCES = "sources"
ESTIMATE = "estimate"
MEASURE = "measure"
MEASURE_REPLY = "measure_reply"
DETECT = "detect"
DETECT_REPLY = "detect_reply"
STATUS = "status"
STATUS_REPLY = "status_reply"
CONFIRM = "confirm"
"""A robot asks the field whether sources its peers declared are real before it adopts them."""
CONFIRM_REPLY = "confirm_reply"
LOCATE = "locate"
LOCATE_REPLY = "locate_reply"
JOIN = "join"
"""A restarted robot's announcement: it takes part again from iteration ``t``."""
CLOCK = "clock"
"""A robot replaying an asynchronous run's seeded schedule over a network has done its event
of tick ``t``: what it published then, and whether that was its last (agent.replay)."""
RUN = "run"
"""Run bookkeeping for observers: a robot's start/finish, the field's scenario (JSON info)."""
RUN_EVENTS = ("start", "finish", "scenario")

Mode = Literal["warmup", "sensing", "seeking"]
MODES: tuple[Mode, ...] = get_args(Mode)
"""What a robot may say it is doing: the warm-up, exploring (active sensing), or seeking a
target."""

REPLY_OF: dict[str, str] = {
    MEASURE: MEASURE_REPLY,
    DETECT: DETECT_REPLY,
    STATUS: STATUS_REPLY,
    CONFIRM: CONFIRM_REPLY,
    LOCATE: LOCATE_REPLY,
}
"""Request kind -> reply kind; requests go to the field server, replies come only from it."""
REQUEST_KINDS, REPLY_KINDS = frozenset(REPLY_OF), frozenset(REPLY_OF.values())
ADDRESSED_KINDS = frozenset({CONSENSUS})
"""Kinds that must carry a recipient (``to``): gossip goes to those who may read it."""
PEER_KINDS = (STATE, SAMPLES, CONSENSUS, SOURCES, JOIN, CLOCK)
"""What a robot reads from its peers; estimates and run events are for observers only."""

# Hostile-input limits; generous for the swarm sizes we run, small enough to bound memory.
MAX_LIST = 65_536
MAX_BYTES = 4 * 2**20

_KIB = 2**10
SIZE_CAPS: dict[str, int] = {
    STATE: 1 * _KIB,
    CONSENSUS: 1024 * _KIB,
    SAMPLES: 1024 * _KIB,
    SOURCES: 64 * _KIB,
    JOIN: 1 * _KIB,
    CLOCK: 1 * _KIB,
    ESTIMATE: 4096 * _KIB,
    RUN: 64 * _KIB,
    **{kind: 1 * _KIB for kind in (*REPLY_OF, *REPLY_OF.values())},
    **dict.fromkeys((CONFIRM, CONFIRM_REPLY, STATUS), 64 * _KIB),  # ids as a sources message
}
"""Largest encoded message of each kind a receiver reads; larger ones are dropped unread.

About 10x to 100x the largest seen (10 robots, 10 sources, 150 iterations: state 106 B,
consensus 1.7 KB, samples 251 B, sources 255 B, estimate 11 KB, run 1.8 KB), so a
legitimate message is never near its cap and a flood of large ones costs little."""
MAX_MESSAGE_BYTES = max(SIZE_CAPS.values())
MAX_STR = 64
MAX_ROUND = 1023
"""Largest round index r: with rounds unbounded, one iteration could fill an inbox."""
_MAX_INT = 2**63 - 1  # ids must fit a signed 64-bit int (loss-model hash, msgpack)
MAX_ITERATIONS = 1_000_000  # the longest run (--max-iters): 9 hours at 30 iterations a second
MAX_T = 10 * MAX_ITERATIONS
"""The latest iteration a message may name, beyond any run: an absurd time is invalid."""


@dataclass(frozen=True, slots=True)
class Message:
    """One wire message; ``sender == FIELD`` is the field server, ``to is None`` a broadcast."""

    kind: str
    sender: int
    t: int
    r: int = 0
    to: int | None = None
    body: Mapping[str, Any] = field(default_factory=dict)


FieldType = Literal[
    "vec2", "point", "points", "float", "floats", "int", "ints", "str", "bool", "bytes", "f64bytes"
]


@dataclass(frozen=True, slots=True)
class FieldSpec:
    """Schema of one body field.

    ``point``/``points`` are positions on the map (checked against ``bounds`` when the receiver
    gives them), ``vec2`` is any two-float vector (e.g. a velocity), ``f64bytes`` a float64
    little-endian array payload (length multiple of 8, all finite).
    """

    type: FieldType
    optional: bool = False  # None is accepted
    choices: frozenset[str] | None = None  # allowed values of a str field
    min: float | None = None  # lower bound of a number, or of each element of a list
    same_len: str | None = None  # list field that must have the same length as this one
    absent_ok: bool = False  # may be left out (a later addition that older senders lack)


CONFIRM_BODY = {"ids": FieldSpec("ints", min=0), "positions": FieldSpec("points", same_len="ids")}
"""Source claims: ids and where they are."""

SCHEMAS: dict[str, dict[str, FieldSpec]] = {
    STATE: {
        "position": FieldSpec("point"),
        "velocity": FieldSpec("vec2"),
        "mode": FieldSpec("str", choices=frozenset(MODES)),
    },
    SAMPLES: {
        "points": FieldSpec("points"),
        "values": FieldSpec("floats", same_len="points"),
        "owners": FieldSpec("ints", min=0, same_len="points"),  # whom each sample is for
        "complete": FieldSpec("bool", absent_ok=True),  # the sender had every peer's state
    },
    CONSENSUS: {
        "values": FieldSpec("f64bytes"),
        "degree": FieldSpec("int", min=0),
    },
    SOURCES: {
        "ids": FieldSpec("ints", min=0),
        "positions": FieldSpec("points", same_len="ids"),
        "done": FieldSpec("bool", absent_ok=True),  # the sender's self-stop verdict
    },
    ESTIMATE: {
        "position": FieldSpec("point"),
        "mode": FieldSpec("str", choices=frozenset(MODES)),
        "target": FieldSpec("point", optional=True),
        "cell": FieldSpec("bytes"),
        "mean": FieldSpec("f64bytes"),
        "decision_ms": FieldSpec("float", min=0.0),
        "consensus": FieldSpec("f64bytes", absent_ok=True),  # the vector after t_c rounds
    },
    MEASURE: {"position": FieldSpec("point")},
    MEASURE_REPLY: {"value": FieldSpec("float", optional=True)},  # None: refused
    DETECT: {"position": FieldSpec("point")},
    DETECT_REPLY: {
        "id": FieldSpec("int", optional=True, min=0),
        "position": FieldSpec("point", optional=True),
    },
    STATUS: {
        "known": FieldSpec("ints", min=0),
        "positions": FieldSpec("points", same_len="known", absent_ok=True),
    },
    STATUS_REPLY: {"all_found": FieldSpec("bool")},
    CONFIRM: CONFIRM_BODY,
    CONFIRM_REPLY: CONFIRM_BODY,  # the claims the field backs
    LOCATE: {},  # reply: where the robot last sensed (its start if never), the swarm's t
    LOCATE_REPLY: {"position": FieldSpec("point"), "t": FieldSpec("int", min=0)},
    JOIN: {},
    CLOCK: {
        "last": FieldSpec("bool"),  # its last event: it has left the run
        "kinds": FieldSpec("ints", min=0),  # the PEER_KINDS it broadcast (their indices)
        "to": FieldSpec("ints", min=0),  # whom it sent its gossip
    },
    RUN: {
        "event": FieldSpec("str", choices=frozenset(RUN_EVENTS)),
        "info": FieldSpec("bytes"),  # UTF-8 JSON object, read only by observers
    },
}


# --------------------------------------------------------------------------- scalar checks


def _int(v: Any, name: str, lo: int | None = None, hi: int = _MAX_INT) -> int:
    if isinstance(v, bool | np.bool_) or not isinstance(v, int | np.integer):
        raise InvalidMessage(f"{name}: expected int")
    i = int(v)
    if (lo is not None and i < lo) or i > hi:
        raise InvalidMessage(f"{name}: out of range")
    return i


def _float(v: Any, name: str, lo: float | None = None) -> float:
    if isinstance(v, bool | np.bool_) or not isinstance(v, int | float | np.integer | np.floating):
        raise InvalidMessage(f"{name}: expected number")
    try:
        f = float(v)
    except OverflowError:
        raise InvalidMessage(f"{name}: out of range") from None
    if not math.isfinite(f):
        raise InvalidMessage(f"{name}: not finite")
    if lo is not None and f < lo:
        raise InvalidMessage(f"{name}: below {lo}")
    return f


def _seq(v: Any, name: str) -> list[Any] | tuple[Any, ...]:
    # Length is checked before converting so a huge numpy array is never copied.
    if isinstance(v, np.ndarray):
        if v.ndim == 0 or len(v) > MAX_LIST:
            raise InvalidMessage(f"{name}: bad length")
        return v.tolist()
    if not isinstance(v, list | tuple):
        raise InvalidMessage(f"{name}: expected list")
    if len(v) > MAX_LIST:
        raise InvalidMessage(f"{name}: too long")
    return v


def _vec2(v: Any, name: str) -> tuple[float, float]:
    s = _seq(v, name)
    if len(s) != 2:
        raise InvalidMessage(f"{name}: expected 2 numbers")
    return (_float(s[0], name), _float(s[1], name))


def _point(v: Any, name: str, bounds: Bounds | None) -> tuple[float, float]:
    p = _vec2(v, name)
    if bounds is not None and not on_map(p, bounds):
        raise InvalidMessage(f"{name}: off the map")
    return p


def _bytes(v: Any, name: str) -> bytes:
    if not isinstance(v, bytes | bytearray | memoryview):
        raise InvalidMessage(f"{name}: expected bytes")
    b = bytes(v)
    if len(b) > MAX_BYTES:
        raise InvalidMessage(f"{name}: too large")
    return b


def _field(v: Any, name: str, spec: FieldSpec, bounds: Bounds | None) -> Any:
    if v is None:
        if spec.optional:
            return None
        raise InvalidMessage(f"{name}: missing value")
    kind = spec.type
    if kind == "point":
        return _point(v, name, bounds)
    if kind == "points":
        return tuple(_point(p, name, bounds) for p in _seq(v, name))
    if kind == "vec2":
        return _vec2(v, name)
    if kind == "float":
        return _float(v, name, spec.min)
    if kind == "floats":
        return tuple(_float(x, name, spec.min) for x in _seq(v, name))
    if kind == "int":
        lo = None if spec.min is None else math.ceil(spec.min)
        return _int(v, name, lo)
    if kind == "ints":
        lo = None if spec.min is None else math.ceil(spec.min)
        return tuple(_int(x, name, lo) for x in _seq(v, name))
    if kind == "str":
        if not isinstance(v, str) or len(v) > MAX_STR:
            raise InvalidMessage(f"{name}: expected short str")
        if spec.choices is not None and v not in spec.choices:
            raise InvalidMessage(f"{name}: unknown value")
        return str(v)
    if kind == "bool":
        if not isinstance(v, bool | np.bool_):
            raise InvalidMessage(f"{name}: expected bool")
        return bool(v)
    if kind == "bytes":
        return _bytes(v, name)
    if kind == "f64bytes":
        b = _bytes(v, name)
        unpack_array(b)  # length multiple of 8, all finite
        return b
    raise AssertionError(f"unknown field type {kind!r}")  # schema bug, not input


# --------------------------------------------------------------------------- validate


def validate(msg: Message, *, bounds: Bounds | None = None, n_robots: int | None = None) -> Message:
    """Check ``msg`` against its kind's schema and return a normalised copy.

    ``bounds=((xmin, xmax), (ymin, ymax))`` rejects map positions ("point"/"points" fields:
    position, points, positions, target) off the map; only the receiver knows the map, hence
    a parameter. ``n_robots`` restricts sender/recipient ids to ``FIELD`` or ``0..n_robots-1``.
    """
    if not isinstance(msg, Message):
        raise InvalidMessage("not a Message")
    kind = msg.kind
    if not isinstance(kind, str) or kind not in SCHEMAS:
        raise InvalidMessage("unknown kind")
    hi = _MAX_INT if n_robots is None else n_robots - 1
    sender = _int(msg.sender, "sender", FIELD, hi)
    if kind != RUN and (kind in REPLY_KINDS) != (sender == FIELD):
        raise InvalidMessage("sender: replies come from the field server, all else from robots")
    t = _int(msg.t, "t", 0, MAX_T)
    r = _int(msg.r, "r", 0, MAX_ROUND)
    to = None if msg.to is None else _int(msg.to, "to", FIELD, hi)
    if to is None and kind in ADDRESSED_KINDS:
        raise InvalidMessage("to: kind must be addressed")

    body = msg.body
    if not isinstance(body, Mapping):
        raise InvalidMessage("body: expected map")
    schema = SCHEMAS[kind]
    for key in body:
        if key not in schema:
            raise InvalidMessage(f"body: unknown field {str(key)[:MAX_STR]!r}")
    out: dict[str, Any] = {}
    for name, spec in schema.items():  # schema order: canonical encoding
        if name not in body:
            if spec.absent_ok:
                continue
            raise InvalidMessage(f"body: missing field {name!r}")
        out[name] = _field(body[name], name, spec, bounds)
    for name, spec in schema.items():
        if name in out and spec.same_len is not None and len(out[name]) != len(out[spec.same_len]):
            raise InvalidMessage(f"{name}: length differs from {spec.same_len}")
    return Message(kind, sender, t, r, to, out)


def run_event(sender: int, event: str, info: Mapping[str, Any], t: int = 0) -> Message:
    """A ``run`` message: bookkeeping for observers, never read by a robot."""
    payload = json.dumps(info, sort_keys=True, allow_nan=False).encode()
    return Message(RUN, sender, t, body={"event": event, "info": payload})


def run_event_info(msg: Message) -> dict[str, Any]:
    """The JSON object of a ``run`` message (raises InvalidMessage if it is not one)."""
    try:
        info = json.loads(bytes(msg.body["info"]).decode())
    except (ValueError, UnicodeDecodeError):
        raise InvalidMessage("info: not a JSON object") from None
    if not isinstance(info, dict):
        raise InvalidMessage("info: not a JSON object")
    return info
