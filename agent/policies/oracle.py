"""Oracle: flies straight to the true sources, the benchmark's lower bound.

It is told the scenario's source positions and robot starts, so it needs no
estimate and no exploration.  The sources are split among the robots to
minimise the longest tour, a tour being the straight path from the robot's
start through its sources in the best order (the swarm is done when its
slowest robot is).  Each robot computes the whole split itself, from the same
inputs by the same deterministic search, so all robots agree without talking.
It flies with the same dynamics and the same SeekingMPC settings as DIAS and is
always ``seeking``, so the field's detect runs at every step.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from agent.control.mpc import MpcSettings
from agent.estimate.gp import GaussianProcess
from agent.policy import Decision, RobotView
from swarm.wire.geometry import Point

# Exact search: Held-Karp per robot and subset, then every assignment of sources to
# robots (robots ** sources of them, 16384 for 7 sources and 4 robots).  Beyond these
# bounds the split is greedy (see greedy_split).
EXACT_MAX_SOURCES = 8
EXACT_MAX_ASSIGNMENTS = 4**7


def _path_length(start: np.ndarray, pts: np.ndarray) -> float:
    if len(pts) == 0:
        return 0.0
    hops = np.diff(np.vstack([start[None], pts]), axis=0)
    return float(np.hypot(hops[:, 0], hops[:, 1]).sum())


def best_orders(start: Point, sources: Sequence[Point]) -> list[tuple[float, tuple[int, ...]]]:
    """For every subset mask of ``sources``, the shortest open path from ``start`` through
    it (Held-Karp) as (length, visiting order); ties go to the lower index."""
    p = np.asarray(sources, dtype=float).reshape(-1, 2)
    s = np.asarray(start, dtype=float)
    m = len(p)
    d0 = np.hypot(*(p - s).T)
    d = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1))
    # cost[mask][j]: shortest path from start covering mask and ending at j (j in mask)
    cost = [[np.inf] * m for _ in range(1 << m)]
    prev = [[-1] * m for _ in range(1 << m)]
    for j in range(m):
        cost[1 << j][j] = float(d0[j])
    for mask in range(1, 1 << m):
        for j in range(m):
            c = cost[mask][j]
            if not (mask >> j) & 1 or c == np.inf:
                continue
            for k in range(m):
                if (mask >> k) & 1:
                    continue
                nxt, new = mask | (1 << k), c + float(d[j, k])
                if new < cost[nxt][k]:
                    cost[nxt][k], prev[nxt][k] = new, j
    out: list[tuple[float, tuple[int, ...]]] = [(0.0, ())]
    for mask in range(1, 1 << m):
        end = min(range(m), key=lambda j: (cost[mask][j], j))
        order, cur, j = [], mask, end
        while j >= 0:
            order.append(j)
            cur, j = cur & ~(1 << j), prev[cur][j]
        out.append((cost[mask][end], tuple(reversed(order))))
    return out


def exact_split(sources: Sequence[Point], starts: Sequence[Point]) -> list[tuple[int, ...]] | None:
    """Per robot, its sources in visiting order, minimising the longest tour and then the
    total; every assignment is tried in index order, so ties go to the first.  None when
    the instance is beyond the exact bounds."""
    m, n = len(sources), len(starts)
    if m > EXACT_MAX_SOURCES or n**m > EXACT_MAX_ASSIGNMENTS:
        return None
    tables = [best_orders(st, sources) for st in starts]
    best_key, best = (np.inf, np.inf), None
    for owner in itertools.product(range(n), repeat=m):
        masks = [0] * n
        for k, r in enumerate(owner):
            masks[r] |= 1 << k
        lengths = [tables[r][masks[r]][0] for r in range(n)]
        key = (max(lengths), sum(lengths))
        if key < best_key:
            best_key, best = key, masks
    assert best is not None
    return [tables[r][best[r]][1] for r in range(n)]


def greedy_split(sources: Sequence[Point], starts: Sequence[Point]) -> list[tuple[int, ...]]:
    """Cheapest-insertion heuristic for large instances: repeatedly insert the (source,
    robot, position) that leaves the shortest resulting tour, ties by index.  Not optimal,
    but every robot gets the same answer."""
    p = np.asarray(sources, dtype=float).reshape(-1, 2)
    st = [np.asarray(s, dtype=float) for s in starts]
    tours: list[list[int]] = [[] for _ in starts]
    left = list(range(len(p)))
    while left:
        choice = None
        for k in left:
            for r, tour in enumerate(tours):
                for pos in range(len(tour) + 1):
                    trial = [*tour[:pos], k, *tour[pos:]]
                    length = _path_length(st[r], p[trial])
                    if choice is None or length < choice[0]:
                        choice = (length, k, r, trial)
        assert choice is not None
        _, k, r, trial = choice
        tours[r] = trial
        left.remove(k)
    return [tuple(t) for t in tours]


def split_sources(sources: Sequence[Point], starts: Sequence[Point]) -> list[tuple[int, ...]]:
    """Each robot's source indices in visiting order: exact when small, else greedy."""
    exact = exact_split(sources, starts)
    return exact if exact is not None else greedy_split(sources, starts)


class OraclePolicy:
    """Visit the assigned true sources in tour order by MPC; the lower bound for benchmarks."""

    name = "oracle"

    share_samples = "cell"
    model = GaussianProcess  # not for deciding: the estimate observers score

    def __init__(
        self,
        *,
        sources: Sequence[Point],
        starts: Sequence[Point],
        mpc: MpcSettings = MpcSettings(),
    ) -> None:
        """``sources``: the true source positions in metres, in the field's index order (the
        ids the field's detect returns); ``starts``: every robot's start in metres."""
        self.sources = tuple(tuple(map(float, s)) for s in sources)
        self.starts = tuple(tuple(map(float, s)) for s in starts)
        self.mpc = mpc
        self.split = split_sources(self.sources, self.starts)

    def attach(self, view: RobotView) -> None:
        if not 0 <= view.id < len(self.starts):
            raise ValueError(f"oracle: robot {view.id} has no start (told {len(self.starts)})")
        self.route = self.split[view.id]

    def local_coefficients(self, view: RobotView, t: int) -> None:
        return None  # the oracle needs nobody's estimate

    def target(self, view: RobotView) -> np.ndarray | None:
        """The first own source not yet declared; once the own tour is done, the nearest
        source still undeclared (helping can only end the run sooner); None when none."""
        for k in self.route:
            if k not in view.known:
                return np.array(self.sources[k])
        rest = [k for k in range(len(self.sources)) if k not in view.known]
        if not rest:
            return None
        d = [float(np.hypot(*(view.position - self.sources[k]))) for k in rest]
        return np.array(self.sources[rest[int(np.argmin(d))]])

    def decide(self, view: RobotView, t: int, averaged: np.ndarray | None) -> Decision:
        return Decision("seeking", target=self.target(view))

    def after_move(self, view: RobotView, t: int, decision: Decision) -> None:
        pass
