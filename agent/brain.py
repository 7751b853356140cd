"""One robot's brain: Algorithm 1 of the paper, driven over a Transport.

The brain is the only place where a robot's decisions are made.  It talks to its
peers only through :class:`swarm.link.transport.Transport` messages, and senses and
moves only through its :class:`agent.body.Body` (the paper's simulated robot by
default, whose senses are the field server's).  The in-process swarm and the
per-process Zenoh agent both run this class unchanged; given the same messages it
computes the same bits.

One iteration, in lockstep with the peers (each phase has a deadline; agent.async_brain
has each robot at its own rate):

1. ``measure``  the body's sample at the current position;
2. ``state``    exchange positions, compute the Voronoi cell and neighbours;
3. ``samples``  hand own samples lying in a peer's cell to that peer, once;
4. estimate     fit the GP and predict mean and spread on the grid;
5. ``consensus`` t_c rounds of neighbour averaging of the policy's vector;
6. decide       the policy's hybrid controller, then one step of the body;
7. ``detect`` / ``sources``  declare found sources, merge the peers' (the body confirms);
8. ``estimate`` publish what an observer needs (cell, GP mean, mode);
9. ``status``   ask the experiment supervisor whether the run is over.
"""

from __future__ import annotations

import asyncio
import time

import numpy as np

from agent import policy as contract
from agent.bodies.sim import SimBody
from agent.body import Body
from agent.clock import ComputeClock
from agent.consensus import average_consensus
from agent.control.dynamics import DoubleIntegrator
from agent.control.mpc import SeekingMPC
from agent.estimate.acquisition import nothing_left
from agent.estimate.grid import Grid
from agent.estimate.known_sources import known_positions, residual
from agent.estimate.voronoi import cell_labels, delaunay_neighbours, neighbours
from agent.measured_sources import MeasuredSources
from agent.patience import Patience
from agent.peer_checks import SampleBudget, adopt_backed, new_claims
from agent.policy import Decision, Model, Policy
from agent.robot_view import BrainView
from agent.samples import SampleSet, handed_to
from agent.settings import Settings
from swarm.link.transport import Transport
from swarm.wire.geometry import Bounds
from swarm.wire.messages import (
    ESTIMATE,
    SAMPLES,
    SOURCES,
    STATE,
    STATUS,
    Message,
    pack_array,
    pack_mask,
)


class Brain:
    """The decision logic of robot ``robot_id``; see the module docstring for one iteration."""

    def __init__(
        self,
        robot_id: int,
        start: tuple[float, float],
        bounds: Bounds,
        transport: Transport,
        policy: Policy,
        settings: Settings | None = None,
        seed: int = 0,
        sensor_range: tuple[float, float] | None = None,
        body: Body | None = None,
    ) -> None:
        """``sensor_range``: what the robots' sensor can read (a peer's sample outside it is
        dropped; None: any finite value); ``body``: the robot it drives (None: the
        simulated one of the paper, at ``start``, sensing through the field server)."""
        contract.check_policy(policy)
        self.id = robot_id
        self.settings = settings or Settings()
        self.transport = transport
        self.policy = policy
        self.seed = seed
        self.grid = Grid(bounds, self.settings.grid_size)
        self.dynamics = DoubleIntegrator.on_map(self.grid.extent, self.settings.top_step)
        self.mpc = SeekingMPC(self.dynamics, horizon=policy.mpc.horizon, r=policy.mpc.r)
        self.body: Body = body or SimBody(
            robot_id, start, self.grid, transport, self.settings.timeout, self.dynamics
        )
        self.model: Model = policy.model(self.settings.gp)
        self.samples = SampleSet()
        self.shares_all = policy.share_samples == "all"  # centralised data: all to all
        self.budget = SampleBudget(sensor_range, transport.stats)
        self.patience = Patience(transport, self.settings.peer_budget, self.settings.late_limit)
        self._bounds: np.ndarray | None = None  # on a neighbour's gossip (_gossip_bounds)
        self.visited: list[np.ndarray] = []  # where any robot was, as the state messages said
        self.known: dict[int, tuple[float, float]] = {}  # declared source id -> position
        self.positions: dict[int, np.ndarray] = {}
        self.labels = np.full(self.grid.n, robot_id)
        self.cell = np.ones(self.grid.n, dtype=bool)
        self.neighbours: frozenset[int] = frozenset()
        self._heard: frozenset[int] = frozenset()  # whose state this iteration's cells used
        self.mean = np.zeros(self.grid.n)
        self.std = np.zeros(self.grid.n)
        self.clock = ComputeClock()
        self.decision_ms: list[float] = []
        self.mode = "warmup"
        self._asked_status: tuple[list[int], frozenset[int]] | None = None
        self._members: frozenset[int] = frozenset()  # who took part in the last iteration
        self._all_done = False
        self.over = False  # the run ended: every source found, or the swarm agreed to stop
        self.view = BrainView(self)
        measured = self.settings.confirm == "measured"  # who says where a source is
        self.sources: Body | MeasuredSources = MeasuredSources(self.view) if measured else self.body
        policy.attach(self.view)

    @property
    def state(self) -> np.ndarray:
        """The body's ``(px, py, vx, vy)`` on the unit square."""
        return self.body.state

    @property
    def position(self) -> np.ndarray:
        """Current position in metres."""
        return self.grid.from_unit(self.state[:2])

    # -- Algorithm 1 -------------------------------------------------------------
    async def run(self, max_iters: int, start: int = 0, period: float = 0.0) -> int:
        """Iterate from ``start`` (a rejoin: the iteration it joins at) until the supervisor
        says every source is found or ``max_iters``; returns the iterations run to.  Each
        iteration lasts at least ``period`` seconds (a controller's fixed rate)."""
        for t in range(start, max_iters):
            began = time.monotonic()
            if await self.iterate(t):
                self.over = True
                return t + 1
            if period > 0:
                await asyncio.sleep(began + period - time.monotonic())
        return max_iters

    async def iterate(self, t: int) -> bool:
        """One iteration of Algorithm 1; True when the run is over."""
        self.clock = ComputeClock()
        value = await self.body.sense(t)
        with self.clock:
            if value is not None and self.budget.readable(value, self.id):  # a broken sensor
                self.samples.add(self.position, value, own=True, key=(t, self.id, 0))
        await self.update_voronoi(t)
        await self.hand_off_samples(t)
        k = self.step_of(t)
        with self.clock:
            self.estimate()
            local = contract.local_coefficients(self.policy, self.view, k)
        averaged = await self.neighbour_consensus(t, local)
        with self.clock:
            decision = contract.decide(self.policy, self.view, k, averaged)
            u = self.control(decision)
        await self.move(u, decision)
        with self.clock:
            self.policy.after_move(self.view, k, decision)
        await self.identify_sources(t, decision)
        self.decision_ms.append(1e3 * self.clock.elapsed)
        await self.report(t, decision, averaged)
        return await self.finished(t)

    def step_of(self, t: int) -> int:
        return t  # the policy's iteration (agent.async_brain: the robot's own step count)

    # -- the phases --------------------------------------------------------------
    async def update_voronoi(self, t: int) -> None:
        """Exchange positions with every live peer and recompute the cell."""
        await self.transport.publish(
            Message(
                STATE,
                self.id,
                t,
                body={
                    "position": tuple(self.position),
                    "velocity": tuple(self.state[2:]),
                    "mode": self.mode,
                },
            )
        )
        members = self.transport.members(t)
        for j in members - self._members:  # a peer back from a restart has lost ours
            self.samples.sent.pop(j, None)
            self.budget.forget(j)  # and sends its own again
        self._members = members
        got = await self.patience.collect(STATE, t, 0, members, self.settings.timeout)
        self._heard = frozenset(got)  # whose state this robot's cells were computed from
        with self.clock:
            self.positions = {self.id: self.position}
            self.positions.update({j: np.asarray(m.body["position"]) for j, m in got.items()})
            self.visited.extend(self.positions[j] for j in sorted(self.positions))
            self.labels = cell_labels(self.grid, self.positions)
            self.cell = self.labels == self.id
            self.cell.setflags(write=False)
            if self.settings.neighbours == "delaunay":
                self.neighbours = delaunay_neighbours(self.positions, self.id)
            else:
                self.neighbours = neighbours(self.grid, self.labels, self.id)

    async def hand_off_samples(self, t: int) -> None:
        """Send each own sample lying in a peer's cell to that peer, once; take theirs.
        One message to every member each iteration, each sample labelled with the peer it
        is for (``owners``), so that a peer knows whom to wait for and a swarm of n robots
        publishes n messages, not n^2; ``share_samples = "all"`` (a centralised baseline):
        every own sample to every peer, once, so all hold the same data."""
        peers = sorted(self.transport.members(t) - {self.id})
        self._unsure: frozenset[int] = frozenset()  # peers that may see other neighbours
        if not peers:
            return
        own = np.array(self.samples.own, dtype=int)  # none yet: a sensor that did not answer
        if self.shares_all:
            due = {j: own for j in peers}
        else:
            with self.clock:
                ids = sorted(self.positions)
                pos = np.array([self.positions[i] for i in ids])
                pts = self.samples.X[own]
                owner = np.array(ids)[np.argmin(((pts[:, None, :] - pos[None]) ** 2).sum(-1), 1)]
                due = {j: own[owner == j] for j in set(owner.tolist()) & set(peers)}
        outgoing: list[tuple[int, int]] = []  # (peer, sample index), by peer
        for j in sorted(due):
            sent = self.samples.sent.setdefault(j, set())
            fresh = [int(i) for i in due[j] if int(i) not in sent]
            sent.update(fresh)
            outgoing.extend((j, i) for i in fresh)
        await self._exchange_samples(t, peers, outgoing)

    async def _exchange_samples(self, t: int, peers: list[int], outgoing: list) -> None:
        """It also says if the sender had every peer's state (else its cells are larger)."""
        body = {
            "points": [self.samples.points[i] for _, i in outgoing],
            "values": [self.samples.values[i] for _, i in outgoing],
            "owners": [j for j, _ in outgoing],
            "complete": self._heard >= set(peers),
        }
        await self.transport.publish(Message(SAMPLES, self.id, t, body=body))
        got = await self.patience.collect(SAMPLES, t, 0, peers, self.settings.timeout)
        self._unsure = frozenset(j for j in peers if not (j in got and got[j].body.get("complete")))
        with self.clock:
            for msg in got.values():
                points, values = handed_to(self.id, msg.body)
                if not self.budget.accept(msg.sender, msg.t, values):
                    continue
                for k, (p, v) in enumerate(zip(points, values, strict=True)):
                    self.samples.add(np.asarray(p), v, own=False, key=(msg.t, msg.sender, k))

    def estimate(self) -> None:
        """Fit the GP to the data set and predict mean and spread on the grid.

        The exact GP costs O(n^3) in the number of samples, and a swarm's data
        sets grow with time and team size (10 robots reach thousands).  Beyond
        ``gp.max_samples`` the fit uses the samples nearest this robot, where it
        makes its decisions; farther regions relax towards the prior, which the
        EID then treats as unexplored.  The cap is above what a paper trial
        reaches (about 160 samples), so those runs use the exact GP.

        With shared data (``shares_all``, the centralised baselines) every sample is
        fitted, in canonical order, so every robot fits the same GP as the authors'
        central one did (their untrained GP is grown exactly, so all of it stays cheap).
        """
        X, y = self.samples.X, self.samples.y
        cap = self.settings.gp.max_samples
        if self.shares_all:
            order = self.samples.canonical()
            X, y = X[order], y[order]
        elif 0 < cap < len(y):
            d2 = np.sum((X - self.position) ** 2, axis=1)
            keep = np.sort(np.argsort(d2, kind="stable")[:cap])
            X, y = X[keep], y[keep]
        self.model.fit(X, y)
        self.mean, self.std = self.model.predict(self.grid.points, return_std=True)
        self.mean.setflags(write=False)
        self.std.setflags(write=False)

    async def neighbour_consensus(self, t: int, local: np.ndarray | None) -> np.ndarray | None:
        if local is None:
            return None
        rounds = self.settings.consensus_rounds
        if rounds == 0:
            return local
        # to whoever may count it a neighbour: its own, and any whose view may differ
        unheard = self.transport.alive() - self._heard - {self.id}
        return await average_consensus(
            self.patience,
            t,
            local,
            self.neighbours,
            rounds,
            self.settings.gossip_timeout or self.settings.timeout,
            weighting=self.settings.consensus_weights,
            bounds=self._gossip_bounds(local.size),
            to=self.neighbours | unheard | self._unsure,
        )

    def _gossip_bounds(self, size: int) -> np.ndarray:
        """The policy's bounds on a neighbour's gossip, asked once (they depend on its
        settings and the vector's length only)."""
        if self._bounds is None or self._bounds.size != size:
            self._bounds = contract.gossip_bounds(self.policy, self.view, size)
        return self._bounds

    def control(self, decision: Decision) -> np.ndarray:
        """The decision's control, or the MPC's towards its target (no target: hold here)."""
        if decision.u is not None:
            return decision.u
        goal = self.position if decision.target is None else decision.target
        return self.mpc(self.state, self.grid.to_unit(goal))

    async def move(self, u: np.ndarray, decision: Decision) -> None:
        """Have the body apply ``u`` (and steer to the target).  A control or state that is
        not finite (a solver's failure) is not applied: the robot holds (counted, ``held``)."""
        self.mode = decision.mode
        if not (np.all(np.isfinite(u)) and await self.body.move(u, decision.target)):
            self.body.hold()
            self.transport.stats.held += 1

    async def identify_sources(self, t: int, decision: Decision) -> None:
        """Source identification at the new position, then merge every peer's declarations."""
        if self.settings.found_rule == "paper" or decision.mode == contract.DECLARING_MODE:
            found = await self.sources.detect(t)
            if found is not None:
                self.known.setdefault(*found)
        ids = sorted(self.known)
        body: dict = {"ids": ids, "positions": [self.known[i] for i in ids]}
        if self.settings.stop == "self":
            with self.clock:
                body["done"] = self.nothing_left()
        await self.transport.publish(Message(SOURCES, self.id, t, body=body))
        peers = set(self.positions) - {self.id}
        got = await self.patience.collect(SOURCES, t, 0, peers, self.settings.timeout)
        claims = new_claims(got, self.known)
        if claims:  # a peer's source counts once the body (or own data) backs it
            backed = await self.sources.confirm(t, *zip(*claims, strict=True))
            if backed is not None:  # else asked again next iteration
                adopt_backed(claims, backed, self.known, self.transport.stats)
        # the swarm agrees it is done when every live robot said so for this iteration,
        # and no peer declared a source this robot did not know
        self._all_done = (
            not claims
            and body.get("done", False)
            and all(got.get(j) is not None and got[j].body.get("done", False) for j in peers)
        )

    def seen(self) -> np.ndarray:
        """Every position a robot reported (where the swarm has sampled), n x 2."""
        return np.array(self.visited, dtype=float).reshape(-1, 2)

    def nothing_left(self) -> bool:
        """This robot's verdict: no undiscovered source can remain in its cell.  It looks at
        the residual, the mean minus what the declared sources explain, so that a source
        hidden by a found neighbour's tail still counts as left."""
        s = self.settings
        known = known_positions(self.known)
        points = self.grid.points
        return nothing_left(
            points, residual(points, self.mean, known), self.std, self.cell, known, self.seen(),
            s.stop_beta, s.stop_level, s.stop_radius, s.stop_cover,
        )  # fmt: skip

    async def report(self, t: int, decision: Decision, averaged: np.ndarray | None) -> None:
        """Publish what an observer needs to score and draw the run, and the vector gossip
        left this robot with (so that an observer can measure the consensus disagreement)."""
        body = {
            "position": tuple(self.position),
            "mode": decision.mode,
            "target": None if decision.target is None else tuple(decision.target),
            "cell": pack_mask(self.cell),
            "mean": pack_array(self.mean[self.cell]),
            "decision_ms": self.decision_ms[-1],
        }
        if averaged is not None:
            body["consensus"] = pack_array(averaged)
        await self.transport.publish(Message(ESTIMATE, self.id, t, body=body))

    async def finished(self, t: int) -> bool:
        """With ``stop=self``, whether the swarm agreed that nothing is left.  Otherwise ask
        the supervisor whether every source is found, but only when that may have changed:
        this robot's known sources or the members changed (peers leave when told that the
        run is over, so a robot that lost their last declaration learns it then)."""
        if self.settings.stop == "self":
            return self._all_done
        asked = (sorted(self.known), self.transport.members(t))
        if asked == self._asked_status:
            return False
        body = {"known": asked[0], "positions": [self.known[i] for i in asked[0]]}
        status = Message(STATUS, self.id, t, body=body)  # the field answers for the supervisor
        reply = await self.transport.request(status, self.settings.timeout)
        if reply is None:
            return False  # asked again next iteration (counted as a timeout)
        self._asked_status = asked
        return bool(reply.body["all_found"])


__all__ = ["Brain"]
