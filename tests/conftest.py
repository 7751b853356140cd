"""Test tiers: every test of a slow kind is also marked ``slow``, so that
``pytest -m "not slow"`` is the quick tier for the inner loop (at most 90 s on 2 cores) and
``pytest`` still runs everything.  The kinds are registered in pyproject.toml."""

from __future__ import annotations

import os

import pytest
from threadpoolctl import threadpool_limits

# One BLAS thread in the tests and in every process they start (the robots and the trials
# pin it themselves): the problems are small, and two test workers with two BLAS threads
# each on two cores spin on each other (a GMES test took 10 s with two, 5 s with one).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

SLOW_KINDS = ("processes", "netns", "browser", "study")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if any(item.get_closest_marker(kind) for kind in SLOW_KINDS):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(autouse=True, scope="session")
def _single_blas_thread():
    """The libraries loaded before the variables above took effect, pinned too."""
    with threadpool_limits(limits=1):
        yield
