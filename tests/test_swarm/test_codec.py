"""Wire layer: codec, validation and the loss model."""

from __future__ import annotations

import math
import random
import struct

import msgpack
import numpy as np
import pytest
from wire_helpers import BOUNDS, state

from swarm.link.loss import LossModel, loss_hash
from swarm.wire.codec import decode, encode
from swarm.wire.messages import (
    FIELD,
    SCHEMA_VERSION,
    InvalidMessage,
    Message,
    pack_array,
    pack_mask,
    unpack_array,
    unpack_mask,
    validate,
)


def envelope(**over: object) -> bytes:
    env = {
        "v": SCHEMA_VERSION,
        "kind": "state",
        "from": 1,
        "t": 3,
        "r": 0,
        "to": None,
        "body": {"position": [1.0, 2.0], "velocity": [0.0, 0.0], "mode": "seeking"},
    }
    env.update(over)
    return msgpack.packb(env, use_bin_type=True)


# --------------------------------------------------------------------------- codec


def test_round_trip_bit_exact_floats() -> None:
    tricky = [0.1 + 0.2, 5e-324, 2.2250738585072014e-308 / 3, -0.0, 1e308, math.pi, -1 / 3]
    body = {"points": [[v, v] for v in tricky], "values": tricky, "owners": [4] * len(tricky)}
    got = decode(encode(Message("samples", 2, 7, 0, body=body)))
    assert got.kind == "samples" and (got.sender, got.t, got.r, got.to) == (2, 7, 0, None)
    for a, b in zip(got.body["values"], tricky, strict=True):
        assert struct.pack("<d", a) == struct.pack("<d", b)
    assert got.body["points"][0] == (0.1 + 0.2, 0.1 + 0.2)
    arr = np.array(tricky)
    cons = Message("consensus", 0, 1, 2, 1, body={"values": pack_array(arr), "degree": 3})
    back = unpack_array(decode(encode(cons)).body["values"], n=len(tricky))
    assert back.tobytes() == arr.tobytes()


def test_round_trip_all_kinds_and_normalisation() -> None:
    mask = pack_mask(np.array([True, False, True] * 5))
    msgs = [
        state(0),
        Message("sources", 1, 0, body={"ids": [0, np.int64(3)], "positions": np.ones((2, 2))}),
        Message(
            "estimate",
            1,
            2,
            body={
                "position": (1, 1),
                "mode": "seeking",
                "target": None,
                "cell": mask,
                "mean": pack_array(np.zeros(4)),
                "decision_ms": 0,
            },
        ),
        Message("measure", 3, 1, body={"position": (1.0, 2.0)}),
        Message("measure_reply", FIELD, 1, to=3, body={"value": np.float32(0.5)}),
        Message("detect_reply", FIELD, 1, body={"id": None, "position": None}),
        Message("status", 0, 1, body={"known": []}),
        Message("status_reply", FIELD, 1, body={"all_found": np.bool_(True)}),
    ]
    for msg in msgs:
        got = decode(encode(msg), bounds=BOUNDS, n_robots=4)
        assert got == validate(msg)
        assert decode(encode(got)) == got
    assert validate(msgs[0]).body["velocity"] == (0.0, -0.5)
    assert type(validate(msgs[1]).body["ids"][1]) is int
    assert validate(msgs[1]).body["positions"] == ((1.0, 1.0), (1.0, 1.0))
    assert unpack_mask(mask, 15).tolist() == [True, False, True] * 5


def test_masks_and_arrays_reject_bad_payloads() -> None:
    with pytest.raises(InvalidMessage):
        unpack_array(b"\x00" * 7)
    with pytest.raises(InvalidMessage):
        unpack_array(pack_array(np.zeros(3)), n=4)
    with pytest.raises(InvalidMessage):
        unpack_array(pack_array(np.array([1.0, np.nan])))
    with pytest.raises(InvalidMessage):
        unpack_mask(b"\x01", 3)  # padding bit set
    with pytest.raises(InvalidMessage):
        unpack_mask(b"\x00\x00", 3)


def test_random_bytes_always_invalid_message() -> None:
    rng = random.Random(1234)
    valid = envelope()
    rejected = 0
    for i in range(2000):
        if i % 2:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(64)))
        else:  # mutate a valid message: reaches deeper into msgpack and validation
            b = bytearray(valid)
            for _ in range(rng.randrange(1, 6)):
                b[rng.randrange(len(b))] = rng.randrange(256)
            data = bytes(b[: rng.randrange(1, len(b) + 1)])
        try:
            decode(data, bounds=BOUNDS, n_robots=4)
        except InvalidMessage:  # any other exception type fails the test
            rejected += 1
    assert rejected > 1900  # a few byte flips may leave a valid message


HOSTILE = [
    b"",
    b"\xc1",
    msgpack.packb([1, 2, 3]),
    msgpack.packb("state"),
    envelope(v=2),
    envelope(v=True),
    envelope(kind="nope"),
    envelope(kind=b"state"),
    envelope(**{"from": "1"}),
    envelope(**{"from": True}),
    envelope(**{"from": 99}),
    envelope(**{"from": -2}),
    envelope(**{"from": FIELD}),  # only replies come from the field server
    envelope(t=-1),
    envelope(t=1.0),
    envelope(r=2**63),
    envelope(to="x"),
    envelope(body=[1]),
    envelope(body={"position": [float("nan"), 1.0], "velocity": [0, 0], "mode": "warmup"}),
    envelope(body={"position": [1.0, float("inf")], "velocity": [0, 0], "mode": "warmup"}),
    envelope(body={"position": [1.0], "velocity": [0, 0], "mode": "warmup"}),
    envelope(body={"position": "ab", "velocity": [0, 0], "mode": "warmup"}),
    envelope(body={"position": [1.0, 2.0], "velocity": [0, 0], "mode": "flying"}),
    envelope(body={"position": [1.0, 2.0], "velocity": [True, 0], "mode": "sensing"}),
    envelope(body={"position": [1.0, 2.0], "velocity": [0, 0]}),
    envelope(body={"position": [1, 2], "velocity": [0, 0], "mode": "sensing", "extra": 1}),
    envelope(body={"position": [11.0, 2.0], "velocity": [0, 0], "mode": "sensing"}),  # off map
    envelope(body={"position": [1.0, -0.1], "velocity": [0, 0], "mode": "sensing"}),  # off map
    envelope(kind="samples", body={"points": [[1, 1]], "values": [1.0]}),  # for whom
    envelope(kind="samples", body={"points": [[1, 1]], "values": [1.0, 2.0], "owners": [2]}),
    envelope(kind="samples", body={"points": [[1, 1]], "values": [1.0], "owners": [2, 3]}),
    envelope(kind="samples", body={"points": [[1, 1]], "values": [1.0], "owners": [-1]}),
    envelope(
        kind="samples",
        body={"points": [[1, 1]] * 70_000, "values": [1.0] * 70_000, "owners": [2] * 70_000},
    ),
    envelope(kind="consensus", body={"values": b"", "degree": 1}),  # not addressed
    envelope(kind="consensus", to=2, body={"values": b"\x00" * 9, "degree": 1}),
    envelope(kind="consensus", to=2, body={"values": pack_array(np.array([np.inf])), "degree": 1}),
    envelope(kind="consensus", to=2, body={"values": [1.0], "degree": 1}),
    envelope(kind="consensus", to=2, body={"values": b"", "degree": -1}),
    envelope(kind="sources", body={"ids": [-1], "positions": [[1, 1]]}),
    envelope(kind="measure_reply", body={"value": 1.0}),  # reply not from the field server
    envelope(**{"kind": "status_reply", "from": FIELD, "body": {"all_found": 1}}),
    envelope(kind="state", extra=1),
    msgpack.packb({"v": 1}),
    msgpack.packb(msgpack.ExtType(1, b"x")),
    envelope() + b"\x00",  # trailing data
    b"\x91" * 100_000,  # deeply nested arrays
    msgpack.packb({"v": 1, "kind": "state", "body": b"\x00" * (9 * 2**20)}, use_bin_type=True),
    b"\xdd\xff\xff\xff\xff",  # array header claiming 4G elements
]


@pytest.mark.parametrize("data", HOSTILE, ids=range(len(HOSTILE)))
def test_hostile_inputs_raise_invalid_message(data: bytes) -> None:
    with pytest.raises(InvalidMessage):
        decode(data, bounds=BOUNDS, n_robots=4)


def test_non_bytes_and_invalid_outgoing() -> None:
    with pytest.raises(InvalidMessage):
        decode("not bytes")  # type: ignore[arg-type]
    with pytest.raises(InvalidMessage):
        encode(state(0, x=float("nan")))
    with pytest.raises(InvalidMessage):
        encode(Message("state", 0, 0, body={"position": [1, 2]}))
    body = {"points": [[0, 0]] * 70_000, "values": [0] * 70_000, "owners": [1] * 70_000}
    huge = Message("samples", 0, 0, body=body)
    with pytest.raises(InvalidMessage):
        validate(huge)
    with pytest.raises(InvalidMessage):
        validate(Message("sources", 0, 0, body={"ids": np.zeros(10**6, int), "positions": []}))
    assert decode(envelope()).body["position"] == (1.0, 2.0)


# --------------------------------------------------------------------------- loss


def test_loss_rate_and_determinism() -> None:
    loss = LossModel(p=0.3, seed=7)
    keys = [
        (s, d, t, r) for s in range(10) for d in range(10) for t in range(20) for r in range(10)
    ]
    kept = [loss.keep(s, d, "consensus", t, r) for s, d, t, r in keys]
    assert abs(1 - sum(kept) / len(kept) - 0.3) < 0.01
    assert kept == [LossModel(p=0.3, seed=7).keep(s, d, "consensus", t, r) for s, d, t, r in keys]
    other = [LossModel(p=0.3, seed=8).keep(s, d, "consensus", t, r) for s, d, t, r in keys]
    assert other != kept
    assert all(loss.keep(s, d, "state", t, r) for s, d, t, r in keys[:500])  # not lossy
    assert loss_hash(7, 1, 2, "consensus", 3, 4) == loss_hash(7, 1, 2, "consensus", 3, 4)
    assert all(LossModel(p=0.0).keep(*k[:2], "consensus", *k[2:]) for k in keys[:500])
    assert not any(LossModel(p=1.0).keep(*k[:2], "consensus", *k[2:]) for k in keys[:500])
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError):
            LossModel(p=bad)
