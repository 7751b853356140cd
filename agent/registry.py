"""Policies by name, so a command line or a benchmark can pick one."""

from __future__ import annotations

from collections.abc import Callable

from agent.dias import DiasPolicy
from agent.policy import Policy

POLICIES: dict[str, Callable[[], Policy]] = {
    "dias": DiasPolicy,
}


def make_policy(name: str) -> Policy:
    try:
        return POLICIES[name]()
    except KeyError:
        raise ValueError(f"unknown policy {name!r} (choose from {', '.join(POLICIES)})") from None
