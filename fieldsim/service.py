"""The field's side of the wire: answers measure, detect, status and locate requests.

This is the only code that holds ground truth.  The in-process swarm calls
:meth:`FieldService.handle` directly through the memory bus; the
``dias-fieldsim`` process serves the same method over Zenoh queryables, so a
robot gets the same answers, bit for bit, from either.

``status`` is the experiment supervisor's stop signal: it tells a robot
whether the swarm has found every source (each one handed out by ``detect``
to some robot, or, for robots that confirm sources from their measurements,
declared within the found radius of it), so every robot stops at the same iteration, also one that
missed a peer's declaration.  A robot uses it only to stop, never to decide.

``locate`` is for a robot restarted mid-run (``dias-agent --rejoin``): the world
tells it where it is, where it last sensed, as a real robot's localisation would,
and the swarm's latest iteration, so that it can announce when it joins in.

The field is the physical world, so it trusts no claimed time and refuses what
the world would not allow (and counts it, in :attr:`FieldService.refused`):

* a robot senses only where it is: each ``measure`` or ``detect`` must be at
  most ``max_step`` (a fraction of the map's larger side) per iteration from
  the robot's previous sensing position, starting from its scenario start,
  and never earlier in time than the last one (see :class:`Whereabouts`);
* a robot's time runs at most ``max_lead`` iterations ahead of the swarm's (the
  latest time any other robot still present asked for), so that a claimed
  iteration cannot buy distance: a robot moves at most ``max_step`` per
  iteration of the swarm, however fast it asks.

A refused ``measure`` is answered with no value and a refused ``detect`` finds
nothing, at once, so that a robot waits for nothing and carries on.  ``status``
concerns only the asker's own ids the field handed out (an id it never handed
out is simply not found), and ``confirm`` backs a source a peer declared only if
the field handed out that id at that position: a robot adopts a peer's source
only once the field backs it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Iterable

from fieldsim.scenario import Scenario
from fieldsim.truth import GroundTruth
from swarm.wire.geometry import Point
from swarm.wire.messages import (
    CONFIRM,
    DETECT,
    FIELD,
    LOCATE,
    MAX_T,
    MEASURE,
    STATUS,
    Message,
    run_event,
)

MAX_LEAD = 4
"""How many iterations a robot's sensing time may run ahead of the swarm's: honest robots in
lockstep are at most one apart (a ``detect`` at t counts as time t + 1, while a peer's last
was its ``measure`` at t), and an inbox takes iterations up to 2 ahead."""
MAX_STEP = 0.25
"""Default speed bound: a robot moves at most this fraction of the map's larger side per
iteration.  The fastest step seen is 0.100 (gmes on hard4 trial 0), over two trials each of
dias, dias_plus, greedybo, gmes, doss and the oracle on paper7, hard4 and hard8 (the motion
model caps the control, not the speed); the bound is 2.5 times that, and a scan of the map
at one position per iteration still takes a robot hundreds of iterations."""


class Whereabouts:
    """Where each robot last sensed, and when; the speed bound is checked against it.

    A sensing position has a time: ``measure`` at iteration t is where the robot is at t,
    ``detect`` at t is where it moved to, at t + 1.  Time never goes back, one time has
    one position, and between two times the robot moves at most ``step`` per iteration.
    """

    def __init__(
        self, starts: tuple[Point, ...], step: float, slack: float, lead: int = MAX_LEAD
    ) -> None:
        self._last: dict[int, tuple[int, Point]] = {i: (0, p) for i, p in enumerate(starts)}
        # the latest time each robot asked to sense at, granted or not: the swarm's clock.
        # A refusal still moves it on, so robots refused alike cannot hold each other back,
        # and a robot's claims only ever loosen the others, never itself.
        self._claimed: dict[int, int] = dict.fromkeys(self._last, 0)
        self.step = step
        self.slack = slack
        self.lead = lead

    def allow(self, robot: int, when: int, where: Point, others: Iterable[int] = ()) -> bool:
        """Whether robot ``robot`` may sense at ``where`` at time ``when``, at most
        :attr:`lead` ahead of the latest time the robots ``others`` asked for (none, or
        none known since a restart: no bound); if so, it is recorded there."""
        last = self._last.get(robot)
        if last is None:
            return False
        self._claimed[robot] = max(when, self._claimed.get(robot, when))
        if when < last[0]:
            return False
        swarm = [self._claimed[j] for j in others if j != robot and j in self._claimed]
        if swarm and when > max(swarm) + self.lead:
            return False
        if math.dist(where, last[1]) > self.step * (when - last[0]) + self.slack:
            return False
        self._last[robot] = (when, where)
        return True

    def last(self, robot: int) -> tuple[int, Point]:
        """When and where ``robot`` last sensed (iteration 0 at its start if never)."""
        return self._last[robot]

    def latest(self) -> int:
        """The latest time any robot sensed at: where the swarm is."""
        return max(t for t, _ in self._last.values())

    def to_dict(self) -> dict[str, list]:
        return {str(i): [t, list(p)] for i, (t, p) in sorted(self._last.items())}

    def restore(self, sensed: object, bounds: tuple) -> None:
        """The robots' last sensing times and positions from :meth:`to_dict`'s data;
        ValueError, and nothing changed, unless every robot's entry is sound."""
        if not isinstance(sensed, dict) or set(sensed) != {str(i) for i in self._last}:
            raise ValueError("sensed: one entry per robot of the scenario expected")
        last = {}
        for key, entry in sensed.items():
            ok = isinstance(entry, list) and len(entry) == 2 and _is_int(entry[0], 0)
            ok = ok and isinstance(entry[1], list) and len(entry[1]) == 2
            ok = ok and all(_in(v, lo, hi) for v, (lo, hi) in zip(entry[1], bounds, strict=True))
            if not ok:
                raise ValueError(f"sensed: robot {key}: expected [iteration, [x, y]] on the map")
            last[int(key)] = (entry[0], (float(entry[1][0]), float(entry[1][1])))
        self._last = last
        self._claimed = {}  # where the swarm has got to since is not known: robots tell


def _is_int(v: object, lo: int) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and lo <= v <= MAX_T


def _in(v: object, lo: float, hi: float) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and lo <= v <= hi


class FieldService:
    """Request handler over a :class:`GroundTruth`.

    ``present`` says which robots are still in the run (default: all); the host sets it
    (the memory bus's live robots, the Zenoh field's liveliness), and a robot's time may
    lead only theirs."""

    def __init__(
        self,
        scenario: Scenario,
        seed: int,
        max_step: float = MAX_STEP,
        max_lead: int = MAX_LEAD,
        present: Callable[[], Collection[int]] | None = None,
    ) -> None:
        if isinstance(max_step, bool) or not (0 < max_step < math.inf):
            raise ValueError(f"--max-step must be a number > 0, got {max_step}")
        if not _is_int(max_lead, 1) or max_lead > 1000:
            raise ValueError(f"--max-lead must be an integer in [1, 1000], got {max_lead}")
        self.truth = GroundTruth(scenario, seed)
        side = max(hi - lo for lo, hi in scenario.map)
        self.tolerance = 1e-9 * side
        self.whereabouts = Whereabouts(
            scenario.robot_starts, max_step * side, self.tolerance, max_lead
        )
        everyone = frozenset(range(scenario.n_robots))
        self.present: Callable[[], Collection[int]] = present or (lambda: everyone)
        self.issued: set[int] = set()  # source ids handed out by detect
        self.requests = 0
        self.refused = 0

    def memory(self) -> dict:
        """What the field remembers of the run, as plain data: where and when each robot
        last sensed, and the source ids handed out.  A field restarted with it
        (:meth:`recall`) carries the run on; the noise is keyed, so it needs no memory."""
        return {"sensed": self.whereabouts.to_dict(), "issued": sorted(self.issued)}

    def recall(self, memory: object) -> None:
        """Take up :meth:`memory`'s data; ValueError, and nothing changed, if it is not
        sound for this scenario."""
        if not isinstance(memory, dict) or set(memory) != {"sensed", "issued"}:
            raise ValueError("expected the keys sensed and issued")
        issued = memory["issued"]
        n = len(self.truth.scenario.sources)
        if not isinstance(issued, list) or not all(_is_int(i, 0) and i < n for i in issued):
            raise ValueError(f"issued: expected source ids 0-{n - 1}")
        self.whereabouts.restore(memory["sensed"], self.truth.scenario.map)
        self.issued = set(issued)

    def _reachable(self, msg: Message) -> bool:
        """Whether the robot can be where it says at the time it says (counted if not)."""
        when = msg.t + (msg.kind == DETECT)
        if self.whereabouts.allow(msg.sender, when, msg.body["position"], self.present()):
            return True
        self.refused += 1
        return False

    def _backed(self, source: int, where: Point) -> bool:
        """Whether the field handed out ``source`` and it is at ``where``."""
        return source in self.issued and self.truth.scenario.is_source(source, where)

    def handle(self, msg: Message) -> Message | None:
        """Reply to a validated request message (None for a kind it does not serve).  A
        request the world refuses is answered with nothing sensed, and counted in
        :attr:`refused`."""
        self.requests += 1
        body = msg.body
        if msg.kind == MEASURE:
            value = None
            if self._reachable(msg):
                value = self.truth.measure(body["position"], msg.sender, msg.t)
            reply: dict = {"value": value}
        elif msg.kind == DETECT:
            found = self.truth.detect(body["position"]) if self._reachable(msg) else None
            if found is not None:
                self.issued.add(found[0])
            reply = (
                {"id": None, "position": None}
                if found is None
                else {"id": found[0], "position": found[1]}
            )
        elif msg.kind == STATUS:
            own = set(body["known"]) & self.issued
            for where in body.get("positions", ()):  # and by place (measured confirmation)
                near = self.truth.scenario.source_near(where)
                own |= set() if near is None else {near}
            reply = {"all_found": self.truth.all_found(sorted(own))}
        elif msg.kind == CONFIRM:
            pairs = zip(body["ids"], body["positions"], strict=True)
            backed = sorted({(i, p) for i, p in pairs if self._backed(i, p)})
            reply = {"ids": [i for i, _ in backed], "positions": [p for _, p in backed]}
        elif msg.kind == LOCATE:
            reply = {
                "position": self.whereabouts.last(msg.sender)[1],
                "t": self.whereabouts.latest(),
            }
        else:
            return None
        return Message(f"{msg.kind}_reply", FIELD, msg.t, msg.r, to=msg.sender, body=reply)


def scenario_event(scenario: Scenario, seed: int) -> Message:
    """The field's ``run`` message that lets a recording alone be scored: the truth and seed."""
    return run_event(
        FIELD, "scenario", {"scenario": {"name": scenario.name, **scenario.to_dict()}, "seed": seed}
    )
