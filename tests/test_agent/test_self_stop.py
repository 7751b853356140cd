"""--stop self: the robots agree that nothing is left, without the supervisor."""

from __future__ import annotations

import numpy as np
import pytest

from agent.estimate.acquisition import nothing_left
from agent.estimate.grid import Grid
from agent.settings import Settings
from dias.sim import simulate
from fieldsim import paper_trial

GRID = Grid()
ALL = np.ones(GRID.n, dtype=bool)


def _verdict(residual, std, samples, known=()) -> bool:
    known = np.asarray(known, dtype=float).reshape(-1, 2)
    return nothing_left(GRID.points, residual, std, ALL, known, samples, 2.0, 0.1, 0.5, 1.0)


def test_the_verdict_needs_the_whole_region_seen_and_no_credible_bump() -> None:
    flat, sure = np.zeros(GRID.n), np.full(GRID.n, 0.01)
    everywhere = GRID.points[::7]  # every grid point within 1 m of one of these
    assert _verdict(flat, sure, everywhere)
    # a corner nobody saw (the samples there removed): not done
    unseen = everywhere[np.hypot(*(everywhere - [10, 10]).T) > 2.0]
    assert not _verdict(flat, sure, unseen)
    # the same corner, but a known source there: what is within 0.5 m of it is excused
    # only; the rest of the gap still counts
    assert not _verdict(flat, sure, unseen, known=[(10.0, 10.0)])
    # a bump the size of a weak source, residual + 2 sigma = 0.12 > 0.1: not done
    bump = 0.1 * np.exp(-np.sum((GRID.points - [5, 5]) ** 2, axis=1) / 1.7)
    assert not _verdict(bump, sure, everywhere)
    # the same bump at a declared source is explained away by the caller's residual,
    # and the points within 0.5 m of it are excused
    assert _verdict(np.where(np.hypot(*(GRID.points - [5, 5]).T) <= 0.5, 1.0, 0.0), sure,
                    everywhere, known=[(5.0, 5.0)])  # fmt: skip


@pytest.mark.slow
def test_the_swarm_stops_by_itself_together_having_found_everything() -> None:
    sc = paper_trial("paper3", 0)
    r = simulate(sc, policy="dias_plus", settings=Settings(stop="self"), max_iters=400)
    stop = r["stop"]
    assert stop["rule"] == "self" and stop["at"] < 400  # it decided, nobody told it
    assert stop["missed"] == 0 and r["all_found"]
    assert stop["overrun"] == stop["at"] - r["iterations"] > 0
    assert {len(tr) for tr in r["trajectories"]} == {stop["at"] + 1}  # all stopped at once
    # the supervisor's default is untouched: the same trial stops at the last find
    assert simulate(sc, policy="dias_plus", max_iters=400)["stop"]["overrun"] == 0
