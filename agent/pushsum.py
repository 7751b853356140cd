"""Push-sum consensus by running sums: averaging for robots that gossip at their own rates.

Lockstep gossip (agent.consensus) needs every neighbour's value of the same round.  Robots
on their own clocks have none: a neighbour's latest value may be several of its steps old,
and plain averaging of such values drifts, because nothing keeps the swarm's sum.

Push-sum keeps a mass ``z_i = (x_i, w_i)`` per robot, starting at ``(local_i, 1)``.  At each
of its steps a robot splits its mass into d_i + 1 equal shares, keeps one and sends one to
each neighbour; the swarm's total mass never changes, so every ratio ``x_i / w_i`` tends to
the average of the local values (Kempe, Dobra and Gehrke 2003), whatever the order of the
steps.  Each share is sent as a running sum, the total mass sent to that neighbour so far
(Hadjicostis, Dominguez-Garcia and Vaidya 2016): a neighbour takes the difference from the
last sum it took, so a lost or overtaken message delays mass but loses none.  The local
values change as the robots learn; each step adds the change of its own to its mass, so the
ratios track the average of the current local values.

A robot shares its mass only with neighbours that shared theirs with it in the last
``keep`` ticks or became neighbours in them (two robots that meet mid-run have given each
other nothing yet), and with none whose last share it refused: a member that takes mass
and gives none, or none believable (agent.async_brain), stops receiving any once its
trial is over. The weight it took is the swarm's loss, and a robot whose weight has
drained has a ratio that its own changes move many times over; agent.async_brain keeps
what a robot acts on within the policy's gossip bounds, where the average of the locals
lies. A robot sends its running sum to a neighbour
for ``keep`` ticks after its last share to it, so a neighbour that stops being one still
receives what it was sent (mass not taken by then waits until the two are neighbours
again; a sum only ever grows, so none is counted twice).
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np


class PushSum:
    """One robot's push-sum state: its mass, and the running sums it sent and took."""

    def __init__(self, keep: int) -> None:
        self.keep = keep
        self.mass: np.ndarray | None = None  # (x_1..x_m, w)
        self._local: np.ndarray | None = None
        self._early: np.ndarray | None = None  # shares taken before the first step
        self._sent: dict[int, tuple[np.ndarray, int]] = {}  # peer -> (running sum, last share)
        self._taken: dict[int, tuple[int, np.ndarray]] = {}  # peer -> (its tick, running sum)
        self._given: dict[int, int | None] = {}  # peer -> tick of its last share taken (None:
        # its last was refused)
        self._met: dict[int, int] = {}  # peer -> tick it last became a neighbour

    def take(self, peer: int, t: int, running: np.ndarray) -> np.ndarray | None:
        """Take ``peer``'s running sum sent at tick ``t``: returns the mass it adds (None if
        an older or equal sum was already taken); the caller adds it with :meth:`add`."""
        last = self._taken.get(peer)
        if last is not None and t <= last[0]:
            return None
        delta = running - (last[1] if last is not None else 0.0)
        self._taken[peer] = (t, running)
        return delta

    def add(self, peer: int, now: int, delta: np.ndarray) -> None:
        """Add a share taken from ``peer`` at tick ``now`` (before this robot's first step:
        kept until it)."""
        self._given[peer] = now
        self._early = delta if self._early is None else self._early + delta
        if self.mass is not None:
            self.mass, self._early = self.mass + self._early, None

    def step(
        self, local: np.ndarray, neighbours: Collection[int], now: int
    ) -> tuple[np.ndarray, dict[int, np.ndarray]]:
        """Return the estimate, add the change of the local value, split the mass among
        this robot and ``neighbours``; return also the running sum for each recipient.

        The estimate is the ratio before the change is added.  Added whole to a mass that
        may be a small part of this robot's share of the swarm's weight, a change moves the
        ratio by itself over that weight, many times what it moves the average; before it,
        the ratio is the swarm's average as mixed so far, and the next exchanges mix the
        change in (measured in docs/algorithm.md, "Robots on their own clocks")."""
        local = np.asarray(local, dtype=np.float64).ravel()
        first = self.mass is None or self.mass.size != local.size + 1
        if first:
            self.mass = np.append(local, 1.0)
            if self._early is not None and self._early.size == self.mass.size:
                self.mass = self.mass + self._early
            self._early = None
        estimate = self.mass[:-1] / self.mass[-1]  # before the change: see the docstring
        if not first:
            self.mass = self.mass + np.append(local - self._local, 0.0)
        self._local = local
        # only to a neighbour that gives too, once it had time to (``keep`` ticks after it
        # became one): one that takes mass and gives none back, or none believable, would
        # drain the swarm's weight and leave every ratio to the changes of the locals
        self._met = {j: self._met.get(j, now) for j in neighbours}
        fair = [j for j in sorted(neighbours) if self._gives(j, now)]
        share = self.mass / (len(fair) + 1)
        for j in fair:
            running = self._sent.get(j, (np.zeros_like(share), now))[0]
            self._sent[j] = (running + share, now)
        self.mass = share
        recent = sorted(j for j, (_, last) in self._sent.items() if now - last <= self.keep)
        return estimate, {j: self._sent[j][0] for j in recent}

    def refuse(self, peer: int) -> None:
        """``peer`` sent a share no working robot could: it is given no mass until it gives
        a believable one."""
        self._given[peer] = None

    def _gives(self, peer: int, now: int) -> bool:
        """Whether ``peer`` gave within ``keep`` ticks, or is on trial: it became a neighbour
        at most ``keep`` ticks ago and its last share was not refused.  The trial is what
        lets two robots that meet mid-run start (neither has given to the other yet); a
        member that only takes gets one trial each time it comes into range."""
        last = self._given.get(peer, -1)
        if last is None:
            return False
        return now - max(last, self._met[peer]) <= self.keep


def plausible_share(
    delta: np.ndarray, running: np.ndarray, bounds: np.ndarray | None, n_robots: int
) -> bool:
    """Whether a neighbour's share ``delta`` (of its running sum ``running``) is one a
    working robot could send: a positive weight of at most ``n_robots`` (the swarm's total
    weight), values of at most ``n_robots`` times the policy's gossip ``bounds`` (the swarm's
    total mass), and a running sum whose ratio is within ``n_robots`` times the bounds.  A
    single share's ratio may exceed the bounds (a robot of little weight adds the change of
    its local value whole), but all a robot ever sent is a mix of its estimates.  So what a
    hostile member injects has a ratio within n times the bounds, and the swarm's average
    stays within them however long it goes on; it can still bias the average that far
    (docs/algorithm.md)."""
    if not np.all(np.isfinite(delta)) or not 0.0 < delta[-1] <= n_robots:
        return False
    if bounds is None:
        return True
    limit = n_robots * bounds
    return bool(
        np.all(np.abs(delta[:-1]) <= limit) and np.all(np.abs(running[:-1]) <= limit * running[-1])
    )


__all__ = ["PushSum", "plausible_share"]
