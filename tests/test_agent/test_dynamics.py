"""The motion model's top speed: a cap in metres, checked against the closed form."""

from __future__ import annotations

import numpy as np
import pytest

from agent.control.dynamics import DoubleIntegrator
from agent.settings import Settings
from dias.sim import simulate
from fieldsim.generate import random_scenario


def metric_steps(dyn: DoubleIntegrator, u: np.ndarray, n: int, side: float) -> np.ndarray:
    """Lengths in metres of ``n`` steps from rest at the map's centre under control ``u``."""
    s = np.array([0.5, 0.5, 0.0, 0.0])
    out = []
    for _ in range(n):
        nxt = dyn.step(s, u)
        out.append(side * float(np.hypot(*(nxt[:2] - s[:2]))))
        s = nxt
    return np.array(out)


def test_a_capped_robot_accelerates_as_the_authors_model_until_its_top_step() -> None:
    # On a 30 m map the uncapped model's k-th step from rest at full thrust is
    # L dt gain (k - 1) dt u_max = 30 * 0.08 * 0.1 (k - 1) = 0.24 (k - 1) m.
    free = metric_steps(DoubleIntegrator(), np.array([1.0, 0.0]), 6, 30.0)
    assert free == pytest.approx(0.24 * np.arange(6), rel=1e-12)
    capped = DoubleIntegrator(top_step=0.25, lengths=(30.0, 30.0))
    steps = metric_steps(capped, np.array([1.0, 0.0]), 6, 30.0)
    assert steps == pytest.approx([0.0, 0.24, 0.25, 0.25, 0.25, 0.25], rel=1e-12)


def test_the_cap_holds_in_metres_on_a_map_that_is_not_square() -> None:
    # 40 m by 10 m: a unit-map velocity along the diagonal is 4 times as fast in x.
    dyn = DoubleIntegrator(top_step=0.3, lengths=(40.0, 10.0))
    s = np.array([0.5, 0.5, 0.0, 0.0])
    for _ in range(30):
        s = dyn.step(s, np.array([0.7, 0.7]))
    metres = dyn.dt * dyn.velocity_gain * np.hypot(40.0 * s[2], 10.0 * s[3])
    assert metres == pytest.approx(0.3, rel=1e-12)
    assert s[2] == pytest.approx(s[3], rel=1e-12)  # the direction in unit coordinates kept


def test_a_top_step_must_be_a_positive_number() -> None:
    with pytest.raises(ValueError, match="top_step must be > 0"):
        Settings(top_step=0.0)
    assert Settings().with_overrides([("top_step", "0.25")]).top_step == 0.25


@pytest.mark.slow
def test_a_swarm_with_a_top_step_never_steps_farther() -> None:
    scenario = random_scenario(3, 4, 3, map_size=30.0, start_cluster=2.0)

    def longest(settings: Settings) -> float:
        result = simulate(scenario, settings=settings, max_iters=12, seed=4)
        paths = [np.asarray(p, float) for p in result["trajectories"]]
        return max(float(np.hypot(*np.diff(p, axis=0).T).max()) for p in paths)

    assert longest(Settings()) > 0.5  # the premise: uncapped, the 30 m map's robots race
    assert longest(Settings(top_step=0.3)) <= 0.3 + 1e-9
