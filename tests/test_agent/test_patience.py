"""agent.patience and the inbox's per-peer patience: a slow or silent peer costs at most
its budget per iteration, and one late iteration after iteration is treated as lost."""

from __future__ import annotations

import asyncio

from agent.patience import Patience
from swarm.link.inbox import Inbox
from swarm.link.transport import TransportStats
from swarm.wire.messages import Message


class Scripted:
    """A transport whose collects cost each peer what the script says (seconds)."""

    robot_id = 0

    def __init__(self, costs: dict[int, float]) -> None:
        self.costs = costs
        self.stats = TransportStats()
        self.waits: list[dict[int, float]] = []  # what each collect was told to wait
        self.gone: list[int] = []

    async def collect(self, kind, t, r, peers, timeout, patience=None):
        self.waits.append(dict(patience))
        for j in peers:
            patience[j] = min(self.costs[j], patience[j])
        await asyncio.sleep(0.03)  # the charge is bounded by the collect's own duration
        return {}

    def lost(self, robot: int) -> None:
        self.gone.append(robot)


def test_a_peer_that_uses_up_its_budget_in_a_row_is_lost_and_the_rest_never() -> None:
    async def main() -> Scripted:
        transport = Scripted({1: 0.02, 2: 0.001})  # robot 1 is slow, robot 2 is not
        patience = Patience(transport, budget=0.05, limit=3)
        for t in range(4):
            for phase in ("state", "samples", "sources"):
                await patience.collect(phase, t, 0, [1, 2] if t < 3 else [2], 5.0)
        return transport

    transport = asyncio.run(main())
    # iteration 0: robot 1 is told 0.05 s, then what is left of it, robot 2 nearly all
    first = transport.waits[:3]
    assert [round(w[1], 6) for w in first] == [0.05, 0.03, 0.01]
    assert all(w[2] > 0.045 for w in first)
    assert transport.stats.late == 3 and transport.stats.by_sender == {1: 3}  # 0, 1, 2
    assert transport.gone == [1] and transport.stats.given_up == 1  # lost after iteration 2


def test_a_gather_waits_for_a_peer_no_longer_than_its_patience_and_says_what_each_cost() -> None:
    async def main() -> tuple[dict, dict[int, float], TransportStats]:
        stats = TransportStats()
        inbox = Inbox(owner=0, stats=stats)
        inbox.put(Message("state", 2, 0, body={}))  # robot 2's is there; robot 1 never comes
        patience = {1: 0.05, 2: 0.05}
        got = await inbox.gather("state", 0, 0, [1, 2], 30.0, patience=patience)
        return got, patience, stats

    got, patience, stats = asyncio.run(main())
    assert list(got) == [2] and patience[2] == 0.0 and patience[1] >= 0.05
    assert stats.timeouts == 1  # it gave up on robot 1, long before the 30 s deadline


def test_a_gather_does_not_give_up_while_its_clock_stands_still() -> None:
    """The deadlines follow the inbox's clock: while it stands (a Zenoh robot's, while the
    field is away) a slow peer is never given up; once it runs again, it is."""

    async def main() -> tuple[dict, dict]:
        inbox = Inbox(owner=0)
        standing = [True]
        base = asyncio.get_running_loop().time()
        inbox.clock = lambda: base if standing[0] else asyncio.get_running_loop().time() - 0.3

        async def late_peer() -> None:
            await asyncio.sleep(0.3)  # three times its patience, on the loop's time
            inbox.put(Message("state", 1, 0, body={}))
            standing[0] = False

        asyncio.get_running_loop().create_task(late_peer())
        first = await inbox.gather("state", 0, 0, [1], 30.0, patience={1: 0.1})
        second = await inbox.gather("state", 1, 0, [1], 30.0, patience={1: 0.1})
        return first, second

    first, second = asyncio.run(main())
    assert list(first) == [1]  # heard after 0.3 s: the clock stood
    assert second == {}  # the clock runs again: given up after its 0.1 s


def test_the_world_clock_stands_still_while_the_field_is_away(monkeypatch) -> None:
    """swarm.link.world_clock: away, the clock stands, for at most its limit per absence;
    back, it runs on from where it stood.  A Zenoh robot's deadlines run on it, stopped
    while the field's token is gone in a run."""
    from swarm.link import world_clock

    now = [100.0]
    monkeypatch.setattr(world_clock.time, "monotonic", lambda: now[0])
    clock = world_clock.WorldClock(limit=5.0)
    start = clock()
    now[0] += 1.0
    assert clock() == start + 1.0  # the field is there: the clock runs
    clock.away()
    now[0] += 3.0
    assert clock() == start + 1.0  # away 3 s: it stood
    clock.back()
    now[0] += 1.0
    assert clock() == start + 2.0
    clock.away()
    now[0] += 8.0  # away longer than the limit: it stood 5 s of the 8
    assert clock() == start + 5.0
