"""The in-memory bus and the inbox: delivery, loss, order, deadlines, the field server."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
from wire_helpers import BOUNDS, state

from swarm.link.inbox import Inbox
from swarm.link.loss import LossModel
from swarm.link.memory import MemoryBus
from swarm.wire.messages import (
    FIELD,
    Message,
    pack_array,
)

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
        gossip = {"values": pack_array(np.array([2.5])), "degree": 1}
        await eps[3].publish(Message("consensus", 3, 1, to=0, body=gossip))
        got = await eps[0].collect("consensus", 1, 0, [3], timeout=1.0)
        assert got[3].body == gossip
        assert await eps[1].collect("consensus", 1, 0, [3], timeout=0.0) == {}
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
            Message("consensus", 1, 0, 1, 0, body={"values": b"", "degree": 1})
        )
        await bus.endpoint(2).publish(state(2))
        got = await bus.endpoint(0).collect("consensus", 0, 1, [1], timeout=5.0)
        assert got == {}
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
        got = await ep.collect("state", 0, 0, [1, 2], timeout=5.0)
        assert list(got) == [1] and ep.stats.timeouts == 0  # it did not wait out 5 s
        assert ep.alive() == frozenset({0, 1})
        await bus.endpoint(2).publish(state(2, t=1))  # the dead are silent
        assert bus.endpoint(2).stats.published == 0
        assert await ep.collect("state", 1, 0, [2], timeout=5.0) == {}
        assert ep.stats.timeouts == 0

    asyncio.run(main())


def test_timeout_when_peer_never_publishes() -> None:
    async def main() -> None:
        bus = MemoryBus(2)
        got = await bus.endpoint(0).collect("state", 0, 0, [1], timeout=0.05)
        assert got == {}
        assert bus.endpoint(0).stats.timeouts == 1

    asyncio.run(main())


def test_collect_wakes_on_later_publish() -> None:
    async def main() -> None:
        bus = MemoryBus(2)

        async def later() -> None:
            await asyncio.sleep(0.01)
            await bus.endpoint(1).publish(state(1))

        task = asyncio.create_task(later())
        got = await bus.endpoint(0).collect("state", 0, 0, [1], timeout=5.0)
        await task
        assert list(got) == [1] and bus.endpoint(0).stats.timeouts == 0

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
        await bus.endpoint(2).publish(state(2, t=2))
        assert [(m.sender, m.t) for m in seen] == [(0, 0), (1, 0), (2, 2)]
        assert late == seen
        assert seen[0].body["velocity"] == (0.0, -0.5)  # normalised, as receivers see it
        assert sum(bus.endpoint(i).stats.delivered for i in range(3)) == 0
        # a loss counts once the receiver waits for the message: robot 2 was sent robot 0's
        # broadcast and robot 1's addressed state of iteration 0, both lost
        assert bus.endpoint(2).stats.lost == 0
        await bus.endpoint(2).collect("state", 0, 0, [0, 1], 1.0)
        assert bus.endpoint(2).stats.lost == 2 and bus.endpoint(2).stats.timeouts == 0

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


def test_an_inbox_holds_only_a_window_of_iterations_under_a_flood() -> None:
    """Once a robot has started, a flood of well-formed messages for far-future iterations
    is dropped and counted, not stored: the inbox holds the window around its iteration."""

    async def main() -> None:
        inbox = Inbox(owner=0)  # window 2 behind, ahead 2
        await inbox.gather("state", 0, 0, [], 1.0)  # the robot has started: t = 0
        for t in range(1000):
            inbox.put(state(1, t=t))
        assert inbox.pending() == 3  # t = 0, 1, 2
        assert inbox.stats.out_of_window == 997 and inbox.stats.delivered == 3
        got = await inbox.gather("state", 1, 0, [1], 1.0)
        assert list(got) == [1]
        await inbox.gather("state", 10, 0, [], 1.0)  # the robot has moved on to t = 10
        for t in range(1000):
            inbox.put(state(1, t=t))
        # older than 8: stale; past 12: out of window; 8..12 kept
        assert sorted({t for _, t, _ in inbox._buckets}) == [8, 9, 10, 11, 12]
        assert inbox.stats.out_of_window == 997 + 987

    asyncio.run(main())
