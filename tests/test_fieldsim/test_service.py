"""The field service: the physical world's limits (a robot senses only where it can be,
a scan learns one place per iteration), the supervisor's status, and a restarted field's
memory."""

from __future__ import annotations

import json
import math

import pytest
from field_helpers import ask, granted, valid_scenario

from fieldsim import Scenario


def test_a_robot_senses_only_where_it_can_be() -> None:
    from fieldsim.service import FieldService

    sc = Scenario.from_dict(valid_scenario())  # robot 0 starts at (1, 2)
    service = FieldService(sc, seed=0, max_step=0.15)  # 1.5 m per iteration on 10 m
    assert granted(service, "measure", 0, 0, position=(1.0, 2.0))  # at its start
    assert not granted(service, "measure", 0, 1, position=(1.0, 4.0))  # 2 m in one step
    assert granted(service, "measure", 0, 1, position=(1.0, 3.4))  # 1.4 m
    assert not granted(service, "measure", 0, 1, position=(1.0, 3.5))  # one place per time
    assert not granted(service, "measure", 0, 0, position=(1.0, 3.4))  # no going back
    # detect at t is where the robot moved to, t + 1: one more step allowed
    assert granted(service, "detect", 0, 1, position=(1.0, 4.8))
    assert granted(service, "measure", 0, 2, position=(1.0, 4.8))  # stayed there
    assert not granted(service, "measure", 1, 0, position=(1.0, 2.0))  # robot 1 is at (2, 2)
    assert service.refused == 4
    refused = ask(service, "measure", 1, 0, position=(1.0, 2.0))
    assert refused.body["value"] is None  # answered at once, with nothing sensed


def test_a_claimed_iteration_buys_no_distance() -> None:
    """The hostile tester's detect at claimed iterations 1000, 2000, ... learnt every true
    position in 0.76 s: a robot's time may lead the other robots' by MAX_LEAD only."""
    from fieldsim.service import MAX_LEAD, FieldService

    sc = Scenario.from_dict(valid_scenario())  # robots at (1, 2), (2, 2), (3, 1), time 0
    service = FieldService(sc, seed=0)
    far = (1.0, 9.5)  # 7.5 m from robot 0's start: 3 steps of 2.5 m
    assert not granted(service, "detect", 0, 1000, position=(2.0, 6.0))
    assert not granted(service, "measure", 0, MAX_LEAD + 1, position=far)
    assert granted(service, "measure", 0, MAX_LEAD, position=(1.0, 2.0))  # the lead's edge
    assert not granted(service, "measure", 0, MAX_LEAD + 1, position=(1.0, 2.0))
    assert granted(service, "measure", 1, 1, position=(2.0, 2.0))  # robot 1 moves on
    assert granted(service, "measure", 0, MAX_LEAD + 1, position=(1.0, 4.4))  # so may robot 0
    # the robots that left hold nobody back; with nobody else present, nothing bounds time
    service.present = lambda: [0]
    assert granted(service, "measure", 0, 50, position=far)


def test_a_restarted_field_does_not_hold_the_swarm_at_its_remembered_times() -> None:
    """Its memory is up to 0.25 s old, several iterations of a fast run: the robots' next
    times are far ahead of it, and each is granted (refused alike, they would hold each
    other back for ever)."""
    from fieldsim.service import MAX_LEAD, FieldService

    sc = Scenario.from_dict(valid_scenario())
    first = FieldService(sc, seed=0)
    for robot in range(3):
        assert granted(first, "measure", robot, 2, position=sc.robot_starts[robot])
    again = FieldService(sc, seed=0)
    again.recall(json.loads(json.dumps(first.memory())))
    later = 2 + 3 * MAX_LEAD
    for robot in range(3):
        assert granted(again, "measure", robot, later, position=sc.robot_starts[robot])
    assert not granted(again, "measure", 0, later + MAX_LEAD + 1, position=sc.robot_starts[0])


def test_the_lead_is_no_wider_than_a_lockstep_needs() -> None:
    """Honest robots in lockstep: measure at t, detect at t (time t + 1), never refused,
    whichever robot runs first; one that waits for nobody is stopped at the lead."""
    from fieldsim.service import MAX_LEAD, FieldService

    sc = Scenario.from_dict(valid_scenario())
    service = FieldService(sc, seed=0)
    for t in range(20):
        for robot in (2, 0, 1) if t % 2 else (0, 1, 2):
            p = sc.robot_starts[robot]
            assert granted(service, "measure", robot, t, position=p)
            assert granted(service, "detect", robot, t, position=p)
    runaway = [granted(service, "measure", 0, t, position=(1.0, 2.0)) for t in range(20, 30)]
    assert runaway == [True] * (MAX_LEAD + 1) + [False] * (9 - MAX_LEAD)  # peers at time 20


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
        if (reply := ask(service, "detect", robot, 0, position=p)).body["id"] is not None
    ]
    near = {r: [p for p in grid if math.dist(p, sc.robot_starts[r]) <= 1.5] for r in range(3)}
    assert answers == []  # no source within reach of a start
    assert all(near.values())
    assert service.refused == 3 * 400 - 3  # one place per robot: its first within reach


def test_status_concerns_only_the_askers_ids_that_the_field_handed_out() -> None:
    """A robot with invented ids (a peer's fakes) hears "not all found", not a refusal, and
    a robot that knows none hears "not all found" although a peer found everything."""
    from fieldsim.service import FieldService

    d = valid_scenario()
    d["sources"] = d["sources"][:1]  # one source, at (2, 6)
    d["robot_starts"] = [[2.0, 5.0], [8.0, 8.0]]
    service = FieldService(Scenario.from_dict(d), seed=0)
    assert ask(service, "status", 0, 0, known=[0, 1]).body["all_found"] is False  # none yet
    assert ask(service, "detect", 0, 0, position=(2.0, 5.8)).body["id"] == 0
    assert ask(service, "status", 1, 1, known=[]).body["all_found"] is False  # not its own
    assert ask(service, "status", 1, 1, known=[0]).body["all_found"] is True
    assert ask(service, "status", 1, 1, known=[0, 5]).body["all_found"] is True  # 5: unknown
    assert service.refused == 0


def test_the_field_backs_a_declared_source_only_where_it_handed_it_out() -> None:
    from fieldsim.service import FieldService

    d = valid_scenario()
    d["robot_starts"] = [[2.0, 5.0], [8.0, 8.0], [5.0, 5.0]]
    service = FieldService(Scenario.from_dict(d), seed=0)
    claims = {"ids": [0, 0, 1, 7], "positions": [(2.0, 6.0), (2.0, 6.1), (8.0, 7.0), (1.0, 1.0)]}
    assert ask(service, "confirm", 1, 0, **claims).body == {"ids": [], "positions": []}
    assert ask(service, "detect", 0, 0, position=(2.0, 5.8)).body["id"] == 0
    backed = ask(service, "confirm", 1, 1, **claims).body
    assert backed == {"ids": [0], "positions": [(2.0, 6.0)]}  # not 0 elsewhere, nor 1, 7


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
    assert ask(fresh, "status", 0, 1, known=[0]).body["all_found"] is False  # none handed out
    again = FieldService(sc, seed=0, max_step=0.15)
    again.recall(memory)
    assert ask(again, "status", 0, 1, known=[0, 1]).body["all_found"] is False  # id 1: not yet
    assert ask(again, "confirm", 0, 1, ids=[0], positions=[(2.0, 6.0)]).body["ids"] == [0]
    assert not granted(again, "measure", 0, 0, position=(2.0, 5.0))  # time does not go back
    assert granted(again, "measure", 0, 1, position=(2.0, 5.8))  # where it was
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
