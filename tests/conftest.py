"""Test tiers: every test of a slow kind is also marked ``slow``, so that
``pytest -m "not slow"`` is the quick tier for the inner loop (at most 90 s on 2 cores) and
``pytest`` still runs everything.  The kinds are registered in pyproject.toml."""

from __future__ import annotations

import pytest

SLOW_KINDS = ("processes", "netns", "browser", "study")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if any(item.get_closest_marker(kind) for kind in SLOW_KINDS):
            item.add_marker(pytest.mark.slow)
