"""Multi-round average consensus (Metropolis gossip) over any Transport.

Each round r = 1..rounds every robot sends its *current* value (the result of round r-1,
not its original value: re-sending the initial value every round collapses t_c rounds into
a single hop) and its degree to whoever may read it (``to``: its neighbours, and any robot
whose view of the swarm may differ from its own), then updates

    x_i <- x_i + sum_{j heard} w_ij (x_j - x_i),   w_ij = 1 / (1 + max(d_i, d_j)),

summing in ascending sender id so the result is bit-for-bit reproducible.

Properties:
* With symmetric neighbour sets and no loss, W is symmetric and doubly stochastic: the sum of
  the values is preserved each round and, on a connected graph, x converges to the exact
  average of the initial values.
* A message lost in one direction drops that edge's term for the receiver only (it keeps its
  own value on that edge, i.e. acts as if x_j = x_i), so exact sum preservation breaks for
  that round; the values still stay in the convex hull of the previous round.
* If every message of a round is lost, the value is left unchanged by that round.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping
from typing import Literal

import numpy as np

from agent.patience import Patience
from agent.peer_checks import plausible_gossip
from swarm.link.transport import Transport
from swarm.wire.messages import CONSENSUS, InvalidMessage, Message, pack_array, unpack_array


def metropolis_weights(degree_i: int, neighbour_degrees: Mapping[int, int]) -> dict[int, float]:
    """Metropolis-Hastings weights w_ij = 1 / (1 + max(d_i, d_j)) for each neighbour j.

    They need only local information (our degree and each neighbour's announced degree), are
    symmetric (w_ij = w_ji) and leave the self weight 1 - sum_j w_ij >= 1/(1+d_i) > 0, which
    makes the iteration converge to the average on any connected undirected graph.
    """
    return {j: 1.0 / (1 + max(degree_i, d_j)) for j, d_j in sorted(neighbour_degrees.items())}


def equal_weights(degree_i: int, neighbour_degrees: Mapping[int, int]) -> dict[int, float]:
    """Equal weights w_ij = 1 / (1 + d_i): the plain mean over self and neighbours (the DIAS
    authors' averaging).  Not symmetric when degrees differ, so it does not preserve the sum."""
    return {j: 1.0 / (1 + degree_i) for j in sorted(neighbour_degrees)}


Weighting = Literal["metropolis", "equal"]
WEIGHTINGS: dict[Weighting, Callable[[int, Mapping[int, int]], dict[int, float]]] = {
    "metropolis": metropolis_weights,
    "equal": equal_weights,
}


async def average_consensus(
    transport: Transport | Patience,
    t: int,
    value: np.ndarray,
    neighbours: Collection[int],
    rounds: int,
    timeout: float,
    *,
    round_offset: int = 0,
    weighting: Weighting = "metropolis",
    bounds: np.ndarray | None = None,
    to: Collection[int] | None = None,
) -> np.ndarray:
    """Run ``rounds`` gossip rounds of iteration ``t``; return the new value.

    ``value`` may have any shape (exchanged flattened). A neighbour silent at the deadline of a
    round is omitted for that round; a payload of another length counts as invalid and absent.
    Messages use r = round_offset + 1 .. round_offset + rounds, so several consensus phases
    can share one iteration t without their (kind, t, r) keys colliding.  ``weighting`` is
    a name in :data:`WEIGHTINGS`.  A neighbour's vector with an element beyond ``bounds``
    (elementwise magnitudes) is implausible: dropped for that round, and counted.  ``to``:
    who is sent each round's value (None: the neighbours); each reads only its own
    neighbours', so it must include every robot that counts this one a neighbour.
    """
    me = transport.robot_id
    nbrs = tuple(sorted(set(neighbours) - {me}))
    recipients = nbrs if to is None else tuple(sorted(set(to) - {me}))
    degree = len(nbrs)
    x = np.array(value, dtype=np.float64)  # copy: the caller's array is never modified
    shape, size = x.shape, x.size
    x = x.ravel()
    for k in range(1, rounds + 1):
        r = round_offset + k
        body = {"values": pack_array(x), "degree": degree}
        for j in recipients:
            await transport.publish(Message(CONSENSUS, sender=me, t=t, r=r, to=j, body=body))
        got = await transport.collect(CONSENSUS, t, r, nbrs, timeout)
        heard: dict[int, np.ndarray] = {}
        for j in sorted(got):
            try:
                heard[j] = unpack_array(got[j].body["values"], n=size)
            except InvalidMessage:
                transport.stats.reject(j, "invalid")
        heard = plausible_gossip(heard, bounds, transport.stats)
        weights = WEIGHTINGS[weighting](degree, {j: got[j].body["degree"] for j in heard})
        step = np.zeros_like(x)
        for j, w in weights.items():  # ascending sender id: deterministic floating point
            step += w * (heard[j] - x)
        x = x + step
    return x.reshape(shape)
