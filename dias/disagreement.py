"""How far gossip left each robot from the swarm's true average: the consensus disagreement.

A robot's round-1 consensus message of iteration t carries its local vector x_i (for DIAS,
c_k then I_k), and its estimate carries the vector x^_i that t_c rounds left it with.  The
true swarm average is x- = mean_i x_i over the robots that gossiped at t.  For each half
of the vector (``c_k``, ``I_k``) and each iteration this log measures

    before(t) = sqrt(mean_i |x_i  - x-|^2)   the spread gossip started from,
    after(t)  = sqrt(mean_i |x^_i - x-|^2)   what the t_c rounds left,

and the summary's ``remaining`` is sum_t after / sum_t before: the share of the
disagreement the rounds did not remove (0 the exact average everywhere, 1 no averaging).
It reads only recorded messages, so both bodies and ``dias-report`` measure it alike.
Iterations where the spread was already zero (e.g. DIAS's uniform I_k during warm-up)
add nothing to either sum.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from swarm.wire.messages import CONSENSUS, ESTIMATE, InvalidMessage, Message, unpack_array

PARTS = ("c_k", "I_k")
"""The halves of DIAS's gossiped vector, in order."""


class ConsensusLog:
    """Observer of the round-1 consensus messages and the estimates' ``consensus`` vectors."""

    def __init__(self) -> None:
        self.local: dict[int, dict[int, np.ndarray]] = defaultdict(dict)  # t -> robot -> x_i
        self.after: dict[int, dict[int, np.ndarray]] = defaultdict(dict)  # t -> robot -> x^_i
        self.degree: dict[int, dict[int, int]] = defaultdict(dict)  # t -> robot -> neighbours

    def __call__(self, msg: Message) -> None:
        try:
            if msg.kind == CONSENSUS and msg.r == 1:
                self.local[msg.t].setdefault(msg.sender, unpack_array(msg.body["values"]))
                self.degree[msg.t].setdefault(msg.sender, int(msg.body["degree"]))
            elif msg.kind == ESTIMATE and "consensus" in msg.body:
                self.after[msg.t].setdefault(msg.sender, unpack_array(msg.body["consensus"]))
        except InvalidMessage:
            return

    def summary(self) -> dict[str, Any] | None:
        """Per part the ``remaining`` share and the mean ``before``/``after`` distances, and
        the neighbour graph's mean ``density`` (degree over n - 1); None without gossip."""
        sums = {p: [0.0, 0.0] for p in PARTS}
        n_iters = 0
        density: list[float] = []
        for t in sorted(self.local):
            local, after = self.local[t], self.after.get(t, {})
            robots = sorted(set(local) & set(after))
            sizes = {local[i].size for i in robots} | {after[i].size for i in robots}
            if len(robots) < 2 or len(sizes) != 1 or sizes.pop() % 2:
                continue
            n_iters += 1
            x = np.array([local[i] for i in robots])
            xh = np.array([after[i] for i in robots])
            mean = x.mean(axis=0)
            half = x.shape[1] // 2
            for k, part in enumerate(PARTS):
                cut = slice(k * half, (k + 1) * half)
                sums[part][0] += _rms(x[:, cut] - mean[cut])
                sums[part][1] += _rms(xh[:, cut] - mean[cut])
            n = len(local)
            density.extend(d / (n - 1) for d in self.degree[t].values())
        if n_iters == 0:
            return None
        out: dict[str, Any] = {"iterations": n_iters, "density": float(np.mean(density))}
        for part, (before, after) in sums.items():
            out[part] = {
                "before": before / n_iters,
                "after": after / n_iters,
                "remaining": after / before if before > 0 else 0.0,
            }
        return out


def _rms(rows: np.ndarray) -> float:
    """sqrt(mean_i |row_i|^2)."""
    return float(np.sqrt(np.mean(np.sum(rows**2, axis=1))))
