"""The policies, one file each, and their registry by name.

A factory takes the scenario, or None when the caller has none (a robot process
sees the field only through messages); only the oracle needs it.
:func:`make_policy` builds a fresh policy for one robot with ``-p``
overrides applied to the policy's own constructor parameters
(:mod:`agent.params`).

Other installed packages add policies under the ``dias.policies`` entry-point
group (``docs/plugins.md``); every command then offers them by name.  A
plug-in is imported only when it is asked for, and cannot shadow a built-in.
Without installing anything, ``MODULE:FACTORY`` names a factory in any importable
module (:func:`resolve`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable
from importlib.metadata import entry_points
from typing import TYPE_CHECKING

from agent.params import with_overrides
from agent.policies.dias import DiasPolicy
from agent.policies.dias_plus import DiasPlusPolicy
from agent.policies.doss import DossPolicy
from agent.policies.gmes import GmesPolicy, GmesSeeker
from agent.policies.greedybo import GreedyBOPolicy
from agent.policies.oracle import OraclePolicy
from agent.policy import Policy, PolicyError, check_policy
from swarm.cliutil import one_line

if TYPE_CHECKING:
    from fieldsim.scenario import Scenario


def _oracle(scenario: Scenario | None = None) -> OraclePolicy:
    if scenario is None:
        raise ValueError("the oracle needs the scenario (in-process only)")
    return OraclePolicy(
        sources=[s.position for s in scenario.sources], starts=scenario.robot_starts
    )


ENTRY_POINT_GROUP = "dias.policies"

BUILTIN: dict[str, Callable[..., Policy]] = {
    "dias": lambda scenario=None: DiasPolicy(),
    "dias_gmes": lambda scenario=None: DiasPolicy(seeker=GmesSeeker()),
    "dias_plus": lambda scenario=None: DiasPlusPolicy(),
    "greedybo": lambda scenario=None: GreedyBOPolicy(),
    "doss": lambda scenario=None: DossPolicy(),
    "gmes": lambda scenario=None: GmesPolicy(),
    "oracle": _oracle,
}


def installed_plugins() -> dict[str, Callable[..., Policy]]:
    """Factories that installed packages declare under ``dias.policies``, loaded lazily."""
    found: dict[str, Callable[..., Policy]] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name not in BUILTIN:
            found[ep.name] = lambda scenario=None, ep=ep: ep.load()(scenario)
    return found


POLICIES: dict[str, Callable[..., Policy]] = {**BUILTIN, **installed_plugins()}


def resolve(name: str) -> Callable[..., Policy]:
    """The factory a policy name stands for: a built-in or installed plug-in's name, else
    ``MODULE:FACTORY``, a callable in an importable module that takes the scenario (None in
    a robot process) and returns a fresh policy, as an entry point's does.  ValueError, one
    line, when there is none."""
    if name in POLICIES:
        return POLICIES[name]
    module, sep, attr = name.partition(":")
    if not (sep and module and attr):
        raise ValueError(
            f"unknown policy {name!r} (choose from {', '.join(POLICIES)}, or give "
            "MODULE:FACTORY, e.g. my_package.seekers:factory)"
        )
    try:
        found = importlib.import_module(module)
    except Exception as e:  # the user's module: any error of its import is theirs
        raise ValueError(f"policy {name!r}: cannot import {module}: {one_line(e)}") from None
    factory = getattr(found, attr, None)
    if not callable(factory):
        raise ValueError(f"policy {name!r}: {module} has no callable {attr!r}")
    return factory


def make_policy(
    name: str, scenario: Scenario | None = None, params: Iterable[tuple[str, str]] = ()
) -> Policy:
    """A fresh policy for one robot, with the ``(name, raw value)`` overrides applied;
    ``scenario`` is passed to factories that need it.  ValueError for an unknown policy
    or parameter, or a value its constructor rejects; PolicyError (a ValueError) for a
    policy that breaks the contract (agent.policy.check_policy)."""
    factory = resolve(name)
    params = list(params)
    try:
        policy = factory(scenario)
    except ValueError:
        raise
    except Exception as e:  # a plug-in's factory: whatever it raises is a bad policy
        raise PolicyError(f"policy {name!r}: its factory failed: {one_line(e)}") from None
    policy = with_overrides(policy, params, f"policy {name}") if params else policy
    check_policy(policy)
    return policy
