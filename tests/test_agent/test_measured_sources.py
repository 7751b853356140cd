"""agent.measured_sources: sources declared from measurements alone, checked against the
analytic peak of the field that was sampled, and a whole run in which the field is never
asked where a source is."""

from __future__ import annotations

import asyncio
import math
from types import SimpleNamespace

import numpy as np
import pytest

from agent.measured_sources import ID_STRIDE, MeasuredSources, fitted_peak, surrounds
from agent.settings import Settings

PEAK = np.array([5.03, 4.96])


def bump(points: np.ndarray, variance: float = 0.85) -> np.ndarray:
    d2 = np.sum((points - PEAK) ** 2, axis=1)
    return np.exp(-d2 / (2 * variance)) / (2 * math.pi * variance)


def ring(centre, radius: float, n: int = 8) -> np.ndarray:
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.asarray(centre) + radius * np.column_stack([np.cos(a), np.sin(a)])


def test_the_fitted_peak_of_a_sampled_gaussian_is_its_maximum() -> None:
    points = np.vstack([ring((5.1, 5.0), 0.3), ring((5.1, 5.0), 0.15), [[5.1, 5.0]]])
    for variance in (0.3, 0.85, 2.0):  # narrow to broad: the quadratic holds near the top
        where, value = fitted_peak(points, bump(points, variance), np.array([5.1, 5.0]), 0.4)
        assert np.hypot(*(where - PEAK)) < 0.03, (variance, where)
        assert value == pytest.approx(1 / (2 * math.pi * variance), rel=0.02)


def test_a_slope_a_saddle_noise_and_a_line_of_samples_have_no_peak() -> None:
    points = np.vstack([ring((5.0, 5.0), 0.3), ring((5.0, 5.0), 0.15), [[5.0, 5.0]]])
    centre = np.array([5.0, 5.0])
    assert len(points) >= 12  # the premise: enough samples for a fit to be tried
    assert fitted_peak(points, 0.1 + 0.05 * points[:, 0], centre, 0.4) is None  # a slope
    saddle = (points[:, 0] - 5) ** 2 - (points[:, 1] - 5) ** 2
    assert fitted_peak(points, saddle, centre, 0.4) is None
    # a flat field and the paper's noise: some draws curve down, none significantly
    rng = np.random.default_rng(0)
    d = points - centre
    design = np.column_stack([np.ones(len(d)), d, d**2, d[:, 0] * d[:, 1]])
    curved_down = 0
    for _ in range(200):
        flat = 0.05 + rng.normal(0.0, 0.001, len(points))
        c = np.linalg.lstsq(design, flat, rcond=None)[0]  # 1, x, y, x^2, y^2, xy
        hessian = np.array([[2 * c[3], c[5]], [c[5], 2 * c[4]]])
        curved_down += bool(np.linalg.eigvalsh(hessian).max() < 0)
        assert fitted_peak(points, flat, centre, 0.4) is None
    assert curved_down > 10  # the premise: noise alone often curves down
    line = np.column_stack([np.linspace(4.7, 5.3, 15), np.full(15, 5.0)])  # a robot passing by
    assert fitted_peak(line, bump(line), centre, 0.4) is None
    # six samples fit any quadratic exactly: too few to tell a peak from noise
    assert fitted_peak(points[:6], bump(points[:6]), centre, 0.4) is None


def test_surrounds_means_no_empty_half_plane() -> None:
    centre = np.array([0.0, 0.0])
    assert surrounds(ring(centre, 1.0, 3), centre)
    half = np.array([[1.0, 0.1], [0.0, 1.0], [-1.0, 0.1]])  # all above the x axis
    assert not surrounds(half, centre)
    assert surrounds(np.array([[0.0, 0.0], [1.0, 0.0]]), centre)  # one on it


def _view(X: np.ndarray, own: np.ndarray, position, known=None, seen=None) -> SimpleNamespace:
    return SimpleNamespace(
        id=2, settings=Settings(confirm="measured"), X=X, y=bump(X), own=own,
        position=np.asarray(position), known=known or {}, seen=X if seen is None else seen,
    )  # fmt: skip


def test_a_robot_declares_a_measured_peak_and_not_a_slope_it_climbed() -> None:
    around = np.vstack([ring((5.1, 5.0), 0.3), ring((5.1, 5.0), 0.15)])
    found = asyncio.run(MeasuredSources(_view(around, around, (5.1, 5.0))).detect(0))
    assert found is not None and found[0] == 2 * ID_STRIDE
    assert math.dist(found[1], PEAK) < 0.05
    climb = np.column_stack([np.linspace(2.0, 4.4, 25), np.full(25, 4.96)])  # stops short
    assert asyncio.run(MeasuredSources(_view(climb, climb, (4.4, 4.96))).detect(0)) is None
    # known already: not declared twice
    known = {7: (5.0, 5.0)}
    assert asyncio.run(MeasuredSources(_view(around, around, (5.1, 5.0), known)).detect(0)) is None


def test_a_peers_claim_stands_where_a_robot_was_unless_the_data_contradicts_it() -> None:
    """Backed: a measured peak, and a place on a peer's path this robot has no data of.
    Refused: a place measured low, and one no robot ever reported being at (a flood of
    such claims would otherwise mark the whole map as found)."""
    X = np.vstack([ring((5.1, 5.0), 0.3), ring((1.0, 1.0), 0.3)])  # measured low at (1, 1)
    seen = np.vstack([X, [[7.0, 7.0]]])  # a peer passed (7, 7); this robot has no data there
    sources = MeasuredSources(_view(X, X, (5.0, 5.0), seen=seen))
    claims = [5, 6, 7, 8], [(5.0, 5.0), (1.0, 1.0), (7.1, 7.0), (9.0, 9.0)]
    backed = asyncio.run(sources.confirm(0, *claims))
    assert backed == {"ids": [5, 7], "positions": [(5.0, 5.0), (7.1, 7.0)]}


def test_a_swarm_finds_every_source_without_asking_the_field_where_one_is(monkeypatch) -> None:
    """The field refuses detect and confirm (it would raise): the run still finds every
    source of paper3 trial 0, every declaration within the found radius of one, and the
    supervisor, told where the robots' own declarations are, stops it."""
    import dias.sim
    from dias.sim import simulate
    from fieldsim import paper_trial
    from fieldsim.service import FieldService
    from swarm.wire.messages import CONFIRM, DETECT

    asked: list[str] = []

    class NoTruthAboutSources(FieldService):
        def handle(self, msg):
            asked.append(msg.kind)
            assert msg.kind not in (DETECT, CONFIRM), msg.kind
            return super().handle(msg)

    monkeypatch.setattr(dias.sim, "FieldService", NoTruthAboutSources)
    result = simulate(paper_trial("paper3", 0), settings=Settings(confirm="measured"))
    assert asked  # the premise: the field was asked (for measurements and the status)
    assert result["all_found"], result["sources"]
    assert result["declarations"]["total"] >= 3 and result["declarations"]["false"] == 0
    # the supervisor ended it, counting declarations by place (not at the iteration cap)
    assert result["iterations_run"] == result["iterations"] < 1000
