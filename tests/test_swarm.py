"""Wire layer: codec, validation, loss model and the in-memory bus."""

from __future__ import annotations

import asyncio
import math
import random
import struct
import time

import msgpack
import numpy as np
import pytest

from swarm.codec import decode, encode
from swarm.inbox import Inbox
from swarm.loss import LossModel, loss_hash
from swarm.memory import MemoryBus
from swarm.messages import (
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

BOUNDS = ((0.0, 10.0), (0.0, 5.0))


def state(sender: int, t: int = 0, x: float = 1.0, to: int | None = None) -> Message:
    body = {"position": [x, 2.0], "velocity": (0, -0.5), "mode": "sensing"}
    return Message("state", sender, t, to=to, body=body)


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
    msg = Message(
        "samples", 2, 7, 0, to=4, body={"points": [[v, v] for v in tricky], "values": tricky}
    )
    got = decode(encode(msg))
    assert got.kind == "samples" and (got.sender, got.t, got.r, got.to) == (2, 7, 0, 4)
    for a, b in zip(got.body["values"], tricky, strict=True):
        assert struct.pack("<d", a) == struct.pack("<d", b)
    assert got.body["points"][0] == (0.1 + 0.2, 0.1 + 0.2)
    arr = np.array(tricky)
    cons = Message("consensus", 0, 1, 2, body={"values": pack_array(arr), "degree": 3})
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
    envelope(kind="samples", body={"points": [[1, 1]], "values": [1.0]}),  # not addressed
    envelope(kind="samples", to=2, body={"points": [[1, 1]], "values": [1.0, 2.0]}),
    envelope(kind="samples", to=2, body={"points": [[1, 1]] * 70_000, "values": [1.0] * 70_000}),
    envelope(kind="consensus", body={"values": b"\x00" * 9, "degree": 1}),
    envelope(kind="consensus", body={"values": pack_array(np.array([np.inf])), "degree": 1}),
    envelope(kind="consensus", body={"values": [1.0], "degree": 1}),
    envelope(kind="consensus", body={"values": b"", "degree": -1}),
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
    huge = Message(
        "samples", 0, 0, to=1, body={"points": [[0, 0]] * 70_000, "values": [0] * 70_000}
    )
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


# --------------------------------------------------------------------------- memory bus


def test_broadcast_addressed_and_no_self_delivery() -> None:
    async def main() -> None:
        bus = MemoryBus(4)
        eps = [bus.endpoint(i) for i in range(4)]
        await eps[0].publish(state(0, t=1))
        for i in (1, 2, 3):
            got = await eps[i].collect("state", 1, 0, [0], timeout=1.0)
            assert list(got) == [0] and got[0].body["position"] == (1.0, 2.0)
        assert await eps[0].collect("state", 1, 0, [0], timeout=0.0) == {}
        assert eps[0].inbox.pending() == 0

        await eps[1].publish(state(1, t=1, to=2))
        assert list(await eps[2].collect("state", 1, 0, [1], timeout=1.0)) == [1]
        assert await eps[3].collect("state", 1, 0, [1], timeout=0.0) == {}
        assert eps[3].inbox.pending() == 1  # only robot 0's broadcast
        pts = {"points": [[1, 1]], "values": [2.5]}
        await eps[3].publish(Message("samples", 3, 1, to=0, body=pts))
        got = await eps[0].collect("samples", 1, 0, [3], timeout=1.0)
        assert got[3].body == {"points": ((1.0, 1.0),), "values": (2.5,)}
        assert eps[0].stats.published == 1 and eps[0].stats.delivered == 1
        assert sum(e.stats.delivered for e in eps) == 3 + 1 + 1

        with pytest.raises(ValueError):
            await eps[1].publish(state(2))  # spoofed sender

    asyncio.run(main())


def test_collect_order_independent_of_publish_order() -> None:
    async def run(order: list[int]) -> list[tuple[int, float]]:
        bus = MemoryBus(5)
        for i in order:
            await bus.endpoint(i).publish(state(i, t=2, x=float(i)))
        got = await bus.endpoint(0).collect("state", 2, 0, [4, 2, 1, 3], timeout=1.0)
        return [(s, m.body["position"][0]) for s, m in got.items()]

    expected = [(1, 1.0), (2, 2.0), (3, 3.0), (4, 4.0)]
    assert asyncio.run(run([4, 1, 3, 2])) == expected
    assert asyncio.run(run([1, 2, 3, 4])) == expected


def test_duplicate_ignored_first_wins() -> None:
    async def main() -> None:
        bus = MemoryBus(2)
        a, b = bus.endpoint(0), bus.endpoint(1)
        await a.publish(state(0, x=1.0))
        await a.publish(state(0, x=9.0))
        got = await b.collect("state", 0, 0, [0], timeout=1.0)
        assert got[0].body["position"] == (1.0, 2.0)
        assert b.stats.duplicates == 1 and b.stats.delivered == 1

    asyncio.run(main())


def test_late_and_stale_messages_counted() -> None:
    async def main() -> None:
        bus = MemoryBus(3)
        ep = bus.endpoint(0)
        assert await ep.collect("state", 0, 0, [1], timeout=0.01) == {}
        assert ep.stats.timeouts == 1
        await bus.endpoint(1).publish(state(1, t=0))  # its collect already gave up: late
        await bus.endpoint(2).publish(state(2, t=0))  # not waited on: kept
        assert ep.stats.stale == 1 and ep.inbox.pending() == 1
        await ep.collect("state", 10, 0, [], timeout=0.0)
        assert ep.inbox.pending() == 0  # purged
        await bus.endpoint(2).publish(state(2, t=5))
        assert ep.stats.stale == 2

    asyncio.run(main())


def test_lost_message_does_not_block_collect() -> None:
    async def main() -> None:
        bus = MemoryBus(3, loss=LossModel(p=1.0))
        await bus.endpoint(1).publish(
            Message("consensus", 1, 0, 1, body={"values": b"", "degree": 1})
        )
        await bus.endpoint(2).publish(state(2))
        start = time.perf_counter()
        got = await bus.endpoint(0).collect("consensus", 0, 1, [1], timeout=5.0)
        assert got == {} and time.perf_counter() - start < 0.5
        assert bus.endpoint(0).stats.lost == 1 and bus.endpoint(0).stats.timeouts == 0
        assert list(await bus.endpoint(0).collect("state", 0, 0, [2], timeout=5.0)) == [2]

    asyncio.run(main())


def test_killed_robot_does_not_block_collect() -> None:
    async def main() -> None:
        bus = MemoryBus(3)
        ep = bus.endpoint(0)
        await bus.endpoint(1).publish(state(1))
        loop = asyncio.get_running_loop()
        loop.call_later(0.02, bus.kill, 2)
        start = time.perf_counter()
        got = await ep.collect("state", 0, 0, [1, 2], timeout=5.0)
        assert list(got) == [1] and time.perf_counter() - start < 0.5
        assert ep.alive() == frozenset({0, 1})
        await bus.endpoint(2).publish(state(2, t=1))  # the dead are silent
        assert bus.endpoint(2).stats.published == 0
        start = time.perf_counter()
        assert await ep.collect("state", 1, 0, [2], timeout=5.0) == {}
        assert time.perf_counter() - start < 0.1

    asyncio.run(main())


def test_timeout_when_peer_never_publishes() -> None:
    async def main() -> None:
        bus = MemoryBus(2)
        start = time.perf_counter()
        got = await bus.endpoint(0).collect("state", 0, 0, [1], timeout=0.05)
        elapsed = time.perf_counter() - start
        assert got == {} and 0.04 <= elapsed < 0.5
        assert bus.endpoint(0).stats.timeouts == 1

    asyncio.run(main())


def test_collect_wakes_on_later_publish() -> None:
    async def main() -> None:
        bus = MemoryBus(2)

        async def later() -> None:
            await asyncio.sleep(0.01)
            await bus.endpoint(1).publish(state(1))

        task = asyncio.create_task(later())
        start = time.perf_counter()
        got = await bus.endpoint(0).collect("state", 0, 0, [1], timeout=5.0)
        await task
        assert list(got) == [1] and time.perf_counter() - start < 0.5

    asyncio.run(main())


def test_observer_sees_every_publish_before_loss() -> None:
    async def main() -> None:
        seen: list[Message] = []
        late: list[Message] = []
        bus = MemoryBus(
            3, loss=LossModel(p=1.0, kinds=frozenset({"state"})), observers=[seen.append]
        )
        bus.observe(late.append)
        await bus.endpoint(0).publish(state(0))
        await bus.endpoint(1).publish(state(1, to=2))
        await bus.endpoint(2).publish(state(2, t=4))
        assert [(m.sender, m.t) for m in seen] == [(0, 0), (1, 0), (2, 4)]
        assert late == seen
        assert seen[0].body["velocity"] == (0.0, -0.5)  # normalised, as receivers see it
        assert sum(bus.endpoint(i).stats.delivered for i in range(3)) == 0
        assert sum(bus.endpoint(i).stats.lost for i in range(3)) == 2 + 1 + 2

    asyncio.run(main())


def test_receiver_bounds_reject_off_map() -> None:
    async def main() -> None:
        bus = MemoryBus(2, bounds=BOUNDS)
        await bus.endpoint(0).publish(state(0, x=50.0))  # valid in itself, off this map
        assert bus.endpoint(1).stats.invalid == 1
        assert await bus.endpoint(1).collect("state", 0, 0, [0], timeout=0.0) == {}

    asyncio.run(main())


def test_request_field_server() -> None:
    calls: list[Message] = []

    def field(req: Message) -> Message | None:
        calls.append(req)
        if req.kind == "measure":
            x, y = req.body["position"]
            return Message(
                "measure_reply", FIELD, req.t, req.r, to=req.sender, body={"value": x * y}
            )
        return None

    async def main() -> None:
        bus = MemoryBus(2, field_handler=field)
        ep = bus.endpoint(1)
        reply = await ep.request(Message("measure", 1, 3, body={"position": [2, 3]}), timeout=1.0)
        assert reply is not None and reply.kind == "measure_reply" and reply.body["value"] == 6.0
        assert calls[0].body["position"] == (2.0, 3.0)
        assert await ep.request(Message("status", 1, 3, body={"known": [1]}), timeout=1.0) is None
        assert ep.stats.timeouts == 1
        with pytest.raises(ValueError):
            await ep.request(state(1), timeout=1.0)
        nobody = MemoryBus(1).endpoint(0)
        assert await nobody.request(Message("detect", 0, 0, body={"position": [0, 0]}), 1.0) is None

    asyncio.run(main())


def test_inbox_tombstone_and_alive_directly() -> None:
    async def main() -> None:
        inbox = Inbox(owner=0)
        inbox.mark_lost("state", 0, 0, 1)
        inbox.put(state(1))  # arrives after its tombstone: duplicate
        inbox.put(state(2, to=3))  # addressed to someone else: ignored
        inbox.put(state(0))  # our own: ignored
        got = await inbox.gather("state", 0, 0, [0, 1, 2], 5.0, alive=lambda: {0, 1})
        assert got == {}
        assert inbox.stats.lost == 1 and inbox.stats.duplicates == 1
        assert inbox.stats.delivered == 0 and inbox.stats.timeouts == 0

    asyncio.run(main())
