"""The pieces behind --preset authors and DIAS+, each against an independent reference."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import Delaunay
from scipy.stats import multivariate_normal
from sklearn.gaussian_process import GaussianProcessRegressor

from agent.consensus import equal_weights, metropolis_weights
from agent.estimate.gp import GaussianProcess, GPSettings, make_kernel
from agent.estimate.grid import Grid
from agent.estimate.known_sources import explained, fit_weights
from agent.estimate.peaks import authors_peaks, candidate_peaks
from agent.estimate.voronoi import delaunay_neighbours
from agent.presets import PRESETS, preset_assignments

GRID = Grid()


def _mixture(centres, weights, variances) -> np.ndarray:
    return sum(
        w * multivariate_normal(c, v * np.eye(2)).pdf(GRID.points)
        for c, w, v in zip(centres, weights, variances, strict=True)
    )


def test_known_source_weights_are_recovered_exactly_when_the_model_is_right() -> None:
    centres, weights = np.array([[3.0, 4.0], [7.5, 6.0]]), np.array([1.05, 0.97])
    mean = _mixture(centres, weights, [0.85, 0.85])
    np.testing.assert_allclose(fit_weights(GRID.points, mean, centres), weights, rtol=1e-9)
    np.testing.assert_allclose(explained(GRID.points, centres, weights), mean, atol=1e-12)


@pytest.mark.parametrize("gap", [1.5, 1.8, 2.2])
def test_the_residual_shows_a_source_merged_into_a_found_neighbour(gap: float) -> None:
    """Two sources ``gap`` apart, the first declared: the mean's peaks do not tell them apart
    at 1.5-1.8 m, the residual has a peak within 0.2 m of the hidden one."""
    a, b = np.array([4.03, 5.07]), np.array([4.03 + gap, 5.07])  # off the grid's mirror lines
    mean = _mixture([a, b], [1.05, 1.0], [0.8, 0.9])
    residual = mean - explained(GRID.points, a[None], fit_weights(GRID.points, mean, a[None]))
    assert len(candidate_peaks(GRID, mean)) == (1 if gap < 2 else 2)  # merged below 2 m
    peaks = candidate_peaks(GRID, residual)
    assert np.hypot(*(peaks - b).T).min() < 0.2


def test_delaunay_neighbours_are_the_triangulations_edges() -> None:
    rng = np.random.default_rng(4)
    pts = rng.uniform(0, 10, (7, 2))
    edges = set()
    for simplex in Delaunay(pts).simplices:
        edges |= {frozenset(e) for e in itertools.combinations(simplex.tolist(), 2)}
    positions = dict(enumerate(pts))
    for i in range(7):
        assert delaunay_neighbours(positions, i) == {j for e in edges if i in e for j in e} - {i}
    assert delaunay_neighbours({0: pts[0], 5: pts[1], 9: pts[2]}, 5) == {0, 9}


def test_equal_weights_make_one_round_the_plain_mean_of_self_and_neighbours() -> None:
    x = {0: 1.0, 1: 4.0, 2: 10.0}
    w = equal_weights(2, {1: 1, 2: 3})
    assert x[0] + sum(wj * (x[j] - x[0]) for j, wj in w.items()) == pytest.approx(5.0)
    assert metropolis_weights(2, {1: 1, 2: 3}) != w


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")  # the 1e-5 floor
def test_refitting_afresh_with_restarts_finds_scikit_learns_optimum() -> None:
    rng = np.random.default_rng(1)
    X = rng.uniform(0, 10, (40, 2))
    y = (
        _mixture([[3, 3], [6, 7]], [1.0, 1.0], [0.8, 0.9])[:0].sum()
        + np.exp(-np.sum((X - 4) ** 2, axis=1) / 2) * 0.18
        + rng.normal(0, 0.001, 40)
    )
    s = GPSettings(
        noise_variance=0.1,
        noise_variance_bounds=(1e-5, 1e5),
        signal_variance=1.0,
        signal_variance_bounds=(1e-5, 1e5),
        warm_start=False,
        random_restarts=10,
        max_iter=15000,
    )
    ours = GaussianProcess(s)
    ours.fit(X[:20], y[:20])  # history must not matter without the warm start
    ours.fit(X, y)
    fresh = GaussianProcess(s).fit(X, y)
    ref = GaussianProcessRegressor(make_kernel(s), n_restarts_optimizer=10, random_state=0)
    ref.fit(X, y)
    assert ours.log_marginal_likelihood >= ref.log_marginal_likelihood_value_ - 1e-6
    assert fresh.log_marginal_likelihood >= ref.log_marginal_likelihood_value_ - 1e-6


def test_the_authors_refinement_reuses_the_x_offset_for_y() -> None:
    """Their defect, kept for the preset: the refined point sits on the diagonal of its
    scan window, whatever the true peak's y; ours refines each axis."""
    peak = np.array([5.03, 4.91])
    mean = _mixture([peak], [1.0], [0.85])
    exact = lambda P: 1.0 * multivariate_normal(peak, 0.85 * np.eye(2)).pdf(P)  # noqa: E731
    theirs = authors_peaks(GRID, mean, np.ones(GRID.n, bool), exact)
    ours = candidate_peaks(GRID, mean)
    assert len(theirs) == len(ours) == 1
    ix, iy = np.argmin(np.abs(GRID.xs - peak[0])), np.argmin(np.abs(GRID.ys - peak[1]))
    corner = np.array([0.2 * (ix - 1), 0.2 * (iy - 1)])
    offset = theirs[0] - corner
    assert offset[0] == pytest.approx(offset[1])  # the same index for both axes
    assert abs(theirs[0][0] - peak[0]) < 0.02  # x is found (to the window's 8 mm step)
    assert np.hypot(*(ours[0] - peak)) < 0.02


def test_the_authors_preset_names_only_real_settings() -> None:
    from agent.cli_args import split_params
    from agent.params import tunables
    from agent.policies import make_policy
    from agent.settings import Settings

    robot, policy = split_params(preset_assignments("authors"))
    settings = Settings().with_overrides(robot)
    dias = tunables(make_policy("dias", params=policy))
    assert len(robot) + len(policy) == len(PRESETS["authors"])
    assert settings.gp.noise_variance_bounds == (1e-5, 1e5) and not settings.gp.warm_start
    assert dias["weights"] == "authors" and dias["tau0"] == 0.148 and dias["stale_ck"] is True
    with pytest.raises(ValueError, match="unknown preset"):
        preset_assignments("nope")
