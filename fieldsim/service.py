"""The field's side of the wire: answers measure, detect and status requests.

This is the only code that holds ground truth.  The in-process swarm calls
:meth:`FieldService.handle` directly through the memory bus; the
``dias-fieldsim`` process serves the same method over Zenoh queryables, so a
robot gets the same answers, bit for bit, from either.

``status`` is the experiment supervisor's stop signal: it tells a robot
whether the sources it knows of are all there are, so every robot stops at
the same iteration.  A robot uses it only to stop, never to decide.
"""

from __future__ import annotations

from fieldsim.scenario import Scenario
from fieldsim.truth import GroundTruth
from swarm.messages import FIELD, Message, run_event


class FieldService:
    """Request handler over a :class:`GroundTruth`."""

    def __init__(self, scenario: Scenario, seed: int) -> None:
        self.truth = GroundTruth(scenario, seed)
        self.requests = 0

    def handle(self, msg: Message) -> Message | None:
        """Reply to a validated request message, or None for a kind it does not serve."""
        self.requests += 1
        body = msg.body
        if msg.kind == "measure":
            value = self.truth.measure(body["position"], msg.sender, msg.t)
            reply: dict = {"value": value}
        elif msg.kind == "detect":
            found = self.truth.detect(body["position"])
            reply = (
                {"id": None, "position": None}
                if found is None
                else {"id": found[0], "position": found[1]}
            )
        elif msg.kind == "status":
            reply = {"all_found": self.truth.all_found(body["known"])}
        else:
            return None
        return Message(f"{msg.kind}_reply", FIELD, msg.t, msg.r, to=msg.sender, body=reply)


def scenario_event(scenario: Scenario, seed: int) -> Message:
    """The field's ``run`` message that lets a recording alone be scored: the truth and seed."""
    return run_event(
        FIELD, "scenario", {"scenario": {"name": scenario.name, **scenario.to_dict()}, "seed": seed}
    )
