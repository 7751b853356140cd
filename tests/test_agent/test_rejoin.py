"""The parts of a rejoin, each against the rule it documents: membership from a join
(swarm.link.endpoint), an inbox resumed mid-run (swarm.link.inbox), the field's locate answer
(fieldsim.service).  The whole of it, over processes: tests/test_system/test_launcher.py."""

from __future__ import annotations

import asyncio

from wire_helpers import BOUNDS, state

from fieldsim import paper_trial
from fieldsim.service import FieldService
from swarm.link.inbox import Inbox
from swarm.link.loss import LossModel
from swarm.link.memory import MEMORY_RUN, MemoryBus
from swarm.wire.codec import encode
from swarm.wire.keys import topic
from swarm.wire.messages import FIELD, JOIN, Message

EVERY_KIND = frozenset({"state", "samples", "consensus", "sources", JOIN})


def test_a_lost_robot_is_a_member_again_only_from_the_iteration_of_its_join() -> None:
    async def main() -> None:
        # every message of every kind is lost, except a join: it is control, like a token
        bus = MemoryBus(3, loss=LossModel(p=1.0, kinds=EVERY_KIND), bounds=BOUNDS)
        ep = bus.endpoint(0)
        assert ep.members(0) == {0, 1, 2}  # the robots of the start are members from 0
        ep.lost(1)
        assert ep.members(5) == {0, 2} and ep.alive() == {0, 1, 2}
        await bus.endpoint(1).publish(Message(JOIN, 1, 8))
        assert ep.members(7) == {0, 2} and ep.members(8) == ep.members(9) == {0, 1, 2}
        assert ep.stats.lost == 0 and bus.endpoint(2).members(8) == {0, 1, 2}
        # a join in robot 2's name on robot 1's key is forged and changes nothing
        ep.lost(2)
        forged = Message(JOIN, 2, 0)
        ep._receive(topic(MEMORY_RUN, Message(JOIN, 1, 0)), encode(forged))
        assert ep.stats.forged == 1 and ep.members(100) == {0, 1}

    asyncio.run(main())


def test_an_inbox_resumed_at_t_takes_t_minus_1_and_t_and_nothing_older() -> None:
    inbox = Inbox(owner=0)
    inbox.resume_at(10)
    assert inbox.put(state(1, t=9)) and inbox.put(state(1, t=10))
    assert not inbox.put(state(1, t=5)) and inbox.stats.stale == 1  # older than 8 - window
    assert not inbox.put(state(1, t=11)) and inbox.stats.out_of_window == 1  # past 8 + ahead


def test_the_field_locates_a_robot_where_it_last_sensed_and_says_where_the_swarm_is() -> None:
    scenario = paper_trial("paper3", 0)
    field = FieldService(scenario, seed=0)
    starts = scenario.robot_starts

    def locate(robot: int) -> tuple[tuple[float, float], int]:
        reply = field.handle(Message("locate", robot, 0))
        assert reply is not None and reply.sender == FIELD and reply.to == robot
        return reply.body["position"], reply.body["t"]

    assert locate(1) == (starts[1], 0)  # never sensed: at its start, the swarm at 0
    assert field.handle(Message("measure", 0, 3, body={"position": starts[0]})) is not None
    assert locate(1) == (starts[1], 3)
    moved = (starts[1][0] + 0.1, starts[1][1])
    assert field.handle(Message("detect", 1, 3, body={"position": moved})) is not None
    assert locate(1) == (moved, 4)  # a detect at t is where the robot is at t + 1
