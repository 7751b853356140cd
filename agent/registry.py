"""Policies by name, so a command line or a benchmark can pick one.

A factory takes the scenario, or None when the caller has none (a robot process
sees the field only through messages); only the oracle needs it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from agent.dias import DiasPolicy
from agent.doss import DossPolicy
from agent.greedybo import GreedyBOPolicy
from agent.oracle import OraclePolicy
from agent.policy import Policy

if TYPE_CHECKING:
    from fieldsim.scenario import Scenario


def _oracle(scenario: Scenario | None = None) -> OraclePolicy:
    if scenario is None:
        raise ValueError("the oracle needs the scenario (in-process only)")
    return OraclePolicy([s.position for s in scenario.sources], scenario.robot_starts)


POLICIES: dict[str, Callable[..., Policy]] = {
    "dias": lambda scenario=None: DiasPolicy(),
    "greedybo": lambda scenario=None: GreedyBOPolicy(),
    "doss": lambda scenario=None: DossPolicy(),
    "oracle": _oracle,
}


def make_policy(name: str, scenario: Scenario | None = None) -> Policy:
    """A fresh policy for one robot; ``scenario`` is passed to factories that need it."""
    try:
        factory = POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown policy {name!r} (choose from {', '.join(POLICIES)})") from None
    return factory(scenario)
