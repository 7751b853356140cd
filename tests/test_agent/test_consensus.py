"""Gossip consensus on the memory bus against independent numpy references."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from agent.consensus import average_consensus, metropolis_weights
from swarm.link.loss import LossModel
from swarm.link.memory import MemoryBus, MemoryTransport
from swarm.link.transport import TransportStats
from swarm.wire.messages import Message, pack_array

Graph = dict[int, set[int]]


def path(n: int) -> Graph:
    return {i: {j for j in (i - 1, i + 1) if 0 <= j < n} for i in range(n)}


def ring(n: int) -> Graph:
    return {i: {(i - 1) % n, (i + 1) % n} for i in range(n)}


def random_connected(n: int, p: float, seed: int) -> Graph:
    rng = np.random.default_rng(seed)
    g: Graph = {i: set() for i in range(n)}
    for i in range(1, n):  # random spanning tree keeps it connected
        j = int(rng.integers(i))
        g[i].add(j)
        g[j].add(i)
    for i in range(n):
        for j in range(i + 1, n):
            if rng.random() < p:
                g[i].add(j)
                g[j].add(i)
    return g


def metropolis_matrix(g: Graph) -> np.ndarray:
    """W with W_ij = 1/(1+max(d_i,d_j)) on edges and W_ii = 1 - row sum (built independently)."""
    n = len(g)
    w = np.zeros((n, n))
    for i in range(n):
        for j in g[i]:
            w[i, j] = 1.0 / (1 + max(len(g[i]), len(g[j])))
        w[i, i] = 1.0 - w[i].sum()
    return w


class Spy:
    """A robot's transport that notes, per collect, which senders it returned: who was
    heard in each round, seen from outside the consensus code."""

    def __init__(self, ep: MemoryTransport) -> None:
        self.ep = ep
        self.robot_id = ep.robot_id
        self.stats: TransportStats = ep.stats
        self.heard: list[tuple[int, ...]] = []

    async def publish(self, msg: Message) -> None:
        await self.ep.publish(msg)

    async def collect(self, kind, t, r, peers, timeout) -> dict[int, Message]:
        got = await self.ep.collect(kind, t, r, peers, timeout)
        self.heard.append(tuple(sorted(got)))
        return got


def run(
    g: Graph, x0: np.ndarray, rounds: int, loss: LossModel | None = None, t: int = 0
) -> tuple[np.ndarray, list[list[tuple[int, ...]]]]:
    """Every robot's value after ``rounds`` rounds, and per robot who it heard each round."""

    async def main() -> tuple[list[np.ndarray], list[Spy]]:
        bus = MemoryBus(len(g), loss=loss or LossModel())
        spies = [Spy(bus.endpoint(i)) for i in range(len(g))]
        jobs = [
            average_consensus(spies[i], t, x0[i], g[i], rounds, timeout=5.0) for i in range(len(g))
        ]
        return await asyncio.gather(*jobs), spies

    values, spies = asyncio.run(main())
    assert all(spy.stats.timeouts == 0 for spy in spies)  # nobody waited for a lost message
    return np.array(values), [spy.heard for spy in spies]


def initial(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, 3)) * 10


GRAPHS = {"path5": path(5), "ring6": ring(6), "random8": random_connected(8, 0.3, seed=3)}


@pytest.mark.parametrize("name", GRAPHS)
def test_matches_matrix_power_and_converges(name: str) -> None:
    g = GRAPHS[name]
    x0 = initial(len(g))
    w = metropolis_matrix(g)
    for k in (1, 2, 7):
        x, heard = run(g, x0, k)
        np.testing.assert_allclose(x, np.linalg.matrix_power(w, k) @ x0, rtol=0, atol=1e-12)
        assert all(h == [tuple(sorted(g[i]))] * k for i, h in enumerate(heard))
    x, _ = run(g, x0, 400)
    np.testing.assert_allclose(x, np.tile(x0.mean(axis=0), (len(g), 1)), rtol=0, atol=1e-9)
    np.testing.assert_allclose(x.sum(axis=0), x0.sum(axis=0), rtol=0, atol=1e-9)


def test_multi_round_is_not_one_hop() -> None:
    """Guard against re-sending the original value each round (collapses rounds to one hop)."""
    g = path(5)
    x0 = initial(5, seed=1)
    w = metropolis_matrix(g)
    x, _ = run(g, x0, 3)
    one_hop = w @ x0
    assert np.abs(x - one_hop).max() > 0.1
    # The buggy scheme, for reference: x <- x + sum_j w_ij (x0_j - x) each round.
    buggy = x0.copy()
    for _ in range(3):
        buggy = buggy + np.array(
            [sum(w[i, j] * (x0[j] - buggy[i]) for j in sorted(g[i])) for i in range(5)]
        )
    assert np.abs(x - buggy).max() > 0.1
    np.testing.assert_allclose(x, np.linalg.matrix_power(w, 3) @ x0, rtol=0, atol=1e-12)


def test_total_loss_leaves_values_unchanged() -> None:
    g = ring(6)
    x0 = initial(6, seed=2)
    x, heard = run(g, x0, 5, loss=LossModel(p=1.0))
    assert np.array_equal(x, x0)
    assert all(h == [()] * 5 for h in heard)  # both neighbours missed in each of 5 rounds


def lossy_reference(g: Graph, x0: np.ndarray, rounds: int, loss: LossModel, t: int) -> np.ndarray:
    """Synchronous numpy simulation dropping exactly the (src, dst, round) edges keep() rejects."""
    x = x0.copy()
    for r in range(1, rounds + 1):
        new = x.copy()
        for i in g:
            for j in sorted(g[i]):
                if loss.keep(j, i, "consensus", t, r):
                    new[i] += (x[j] - x[i]) / (1 + max(len(g[i]), len(g[j])))
        x = new
    return x


def test_seeded_loss_deterministic_and_matches_reference() -> None:
    g = random_connected(8, 0.3, seed=5)
    x0 = initial(8, seed=3)
    loss = LossModel(p=0.3, seed=11)
    # t = 2, not 0, so the loss rule's dependence on t is exercised; a robot that has not
    # collected yet is at iteration 0 and accepts at most 2 iterations ahead
    x1, heard1 = run(g, x0, 6, loss=loss, t=2)
    x2, heard2 = run(g, x0, 6, loss=loss, t=2)
    assert np.array_equal(x1, x2) and heard1 == heard2
    ref = lossy_reference(g, x0, 6, loss, t=2)
    np.testing.assert_allclose(x1, ref, rtol=0, atol=1e-12)
    dropped = sum(len(g[i]) - len(h) for i, rounds in enumerate(heard1) for h in rounds)
    edges = sum(len(nb) for nb in g.values()) * 6
    assert 0.15 * edges < dropped < 0.45 * edges
    for i, rounds in enumerate(heard1):  # heard: exactly the edges keep() accepts
        for r, h in enumerate(rounds, start=1):
            assert h == tuple(j for j in sorted(g[i]) if loss.keep(j, i, "consensus", 2, r))
    assert not np.allclose(x1.sum(axis=0), x0.sum(axis=0))  # one-way loss breaks the sum
    assert np.abs(x1 - lossy_reference(g, x0, 6, LossModel(), t=2)).max() > 1e-6


def test_wrong_length_neighbour_is_absent_and_counted() -> None:
    async def main() -> tuple[np.ndarray, TransportStats]:
        bus = MemoryBus(2)
        body = {"values": pack_array(np.zeros(5)), "degree": 1}
        rogue = Message("consensus", 1, 0, 1, to=0, body=body)
        await bus.endpoint(1).publish(rogue)
        ep = bus.endpoint(0)
        x = await average_consensus(ep, 0, np.ones(3), [1], rounds=1, timeout=1.0)
        return x, ep.stats

    x, stats = asyncio.run(main())
    assert np.array_equal(x, np.ones(3))  # the rogue's term is absent, not zeros
    assert stats.delivered == 1 and stats.invalid == 1 and stats.timeouts == 0


def test_metropolis_weights() -> None:
    assert metropolis_weights(2, {5: 1, 3: 4}) == {3: 0.2, 5: 1 / 3}
    assert metropolis_weights(0, {}) == {}
