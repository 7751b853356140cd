"""The field service: the physical world's limits (a robot senses only where it can be,
a scan learns one place per iteration), the supervisor's status, and a restarted field's
memory."""

from __future__ import annotations

import json
import math

import pytest
from field_helpers import ask, valid_scenario

from fieldsim import Scenario


def test_a_robot_senses_only_where_it_can_be() -> None:
    from fieldsim.service import FieldService

    sc = Scenario.from_dict(valid_scenario())  # robot 0 starts at (1, 2)
    service = FieldService(sc, seed=0, max_step=0.15)  # 1.5 m per iteration on 10 m
    assert ask(service, "measure", 0, 0, position=(1.0, 2.0)) is not None  # at its start
    assert ask(service, "measure", 0, 1, position=(1.0, 4.0)) is None  # 2 m in one step
    assert ask(service, "measure", 0, 1, position=(1.0, 3.4)) is not None  # 1.4 m
    assert ask(service, "measure", 0, 1, position=(1.0, 3.5)) is None  # one place per time
    assert ask(service, "measure", 0, 0, position=(1.0, 3.4)) is None  # no going back
    # detect at t is where the robot moved to, t + 1: one more step allowed
    assert ask(service, "detect", 0, 1, position=(1.0, 4.8)) is not None
    assert ask(service, "measure", 0, 2, position=(1.0, 4.8)) is not None  # stayed there
    assert ask(service, "measure", 1, 0, position=(1.0, 2.0)) is None  # robot 1 is at (2, 2)
    assert service.refused == 4


def test_a_scan_of_the_map_learns_at_most_one_place_per_iteration() -> None:
    """The hostile tester's 400-query detect scan found every source; now one answer."""
    from fieldsim.service import FieldService

    sc = Scenario.from_dict(valid_scenario())
    service = FieldService(sc, seed=0)  # the default bound: 2.5 m per iteration on 10 m
    grid = [(0.25 + 9.5 * (k % 20) / 19, 0.25 + 9.5 * (k // 20) / 19) for k in range(400)]
    # every robot id, each grid point, at the next iteration
    answers = [
        reply
        for robot in range(3)
        for p in grid
        if (reply := ask(service, "detect", robot, 0, position=p)) is not None
    ]
    near = {r: [p for p in grid if math.dist(p, sc.robot_starts[r]) <= 1.5] for r in range(3)}
    assert len(answers) == 3  # one per robot: its first point within 2.5 m of its start
    assert all(near.values())
    assert all(a.body["id"] is None for a in answers)  # no source within reach of a start
    assert service.refused == 3 * 400 - 3


def test_status_answers_only_for_ids_the_field_handed_out() -> None:
    from fieldsim.service import FieldService

    d = valid_scenario()
    d["robot_starts"] = [[2.0, 5.0]]  # 1 m from source 0 at (2, 6)
    service = FieldService(Scenario.from_dict(d), seed=0)
    assert ask(service, "status", 0, 0, known=[0, 1]) is None  # nothing found yet
    found = ask(service, "detect", 0, 0, position=(2.0, 5.8))
    assert found is not None and found.body["id"] == 0
    reply = ask(service, "status", 0, 1, known=[0])
    assert reply is not None and reply.body["all_found"] is False
    assert ask(service, "status", 0, 1, known=[0, 1]) is None  # id 1 never handed out


def test_status_answers_for_the_whole_swarm() -> None:
    """A robot that missed a peer's declaration still hears that the search is over."""
    from fieldsim.service import FieldService

    d = valid_scenario()
    d["sources"] = d["sources"][:1]  # one source, at (2, 6)
    d["robot_starts"] = [[2.0, 5.0], [8.0, 8.0]]
    service = FieldService(Scenario.from_dict(d), seed=0)
    assert ask(service, "status", 1, 0, known=[]).body["all_found"] is False
    assert ask(service, "detect", 0, 0, position=(2.0, 5.8)).body["id"] == 0
    assert ask(service, "status", 1, 1, known=[]).body["all_found"] is True  # robot 1 knew none


def test_a_restarted_field_recalls_where_every_robot_was_and_what_it_handed_out() -> None:
    from fieldsim.service import FieldService

    d = valid_scenario()
    d["robot_starts"] = [[2.0, 5.0]]
    sc = Scenario.from_dict(d)
    first = FieldService(sc, seed=0, max_step=0.15)
    assert ask(first, "measure", 0, 0, position=(2.0, 5.0)) is not None
    assert ask(first, "detect", 0, 0, position=(2.0, 5.8)).body["id"] == 0
    memory = json.loads(json.dumps(first.memory()))  # through a file's JSON
    assert memory == {"sensed": {"0": [1, [2.0, 5.8]]}, "issued": [0]}
    fresh = FieldService(sc, seed=0, max_step=0.15)
    assert ask(fresh, "status", 0, 1, known=[0]) is None  # a fresh field handed out nothing
    again = FieldService(sc, seed=0, max_step=0.15)
    again.recall(memory)
    assert ask(again, "status", 0, 1, known=[0]) is not None  # id 0 was handed out
    assert ask(again, "measure", 0, 0, position=(2.0, 5.0)) is None  # time does not go back
    assert ask(again, "measure", 0, 1, position=(2.0, 5.8)) is not None  # where it was
    for bad in (
        {"sensed": {}, "issued": []},  # robot 0 missing
        {"sensed": {"0": [1, [2.0, 50.0]]}, "issued": []},  # off the map
        {"sensed": {"0": [-1, [2.0, 5.0]]}, "issued": []},
        {"sensed": {"0": [1, [2.0, 5.0]]}, "issued": [7]},  # no source 7
        {"sensed": {"0": [1, [2.0, 5.0]]}},
        [],
    ):
        fresh = FieldService(sc, seed=0)
        with pytest.raises(ValueError):
            fresh.recall(bad)
        assert fresh.memory() == {"sensed": {"0": [0, [2.0, 5.0]]}, "issued": []}  # unchanged
