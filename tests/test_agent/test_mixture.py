"""Source-term estimation against fields whose sources are known."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from paths import ROOT

from agent.estimate.grid import Grid
from agent.estimate.mixture import fit_sources
from agent.estimate.peaks import candidate_peaks
from dias.sim import simulate
from fieldsim import paper_trial
from fieldsim.models.gaussian import GaussianField, Source

GRID = Grid()
BOUNDS = np.array([[0.0, 10.0], [0.0, 10.0]])


def _nearest(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For each row of a, the distance to the nearest row of b."""
    if len(b) == 0:
        return np.full(len(a), np.inf)
    return np.min(np.hypot(*(a[:, None, :] - b[None, :, :]).transpose(2, 0, 1)), axis=1)


def _fit(values: np.ndarray, known=()) -> np.ndarray:
    known = np.asarray(known, dtype=float).reshape(-1, 2)
    return fit_sources(GRID.points, values, known, 0.85, 0.03, BOUNDS).positions


def test_a_ridge_of_three_sources_is_three_sources_not_its_maximum() -> None:
    """Three sources 1.6-1.9 m apart in a row make one ridge: the mean's only peak lies
    more than the found radius (0.4 m) from every source.  The fit finds all three."""
    truth = np.array([[3.43, 2.89], [5.06, 3.80], [6.54, 4.45]])
    field = GaussianField([Source(tuple(p), 0.85, 1.05) for p in truth])
    values = field(GRID.points)
    peaks = candidate_peaks(GRID, values)
    assert len(peaks) == 1 and _nearest(peaks, truth)[0] > 0.4  # what DIAS would seek
    found = _fit(values)
    assert len(found) == 3
    assert np.all(_nearest(truth, found) < 0.1)


@pytest.mark.parametrize("gap", [1.5, 1.8, 2.2])
def test_the_neighbour_of_a_declared_source_is_found_with_other_variances(gap: float) -> None:
    """Sources of variance 0.75 and 0.95 (the model assumes 0.85), one declared: the fit
    places one new source, within the found radius of the other."""
    a, b = np.array([4.0, 5.0]), np.array([4.0 + gap, 5.0])
    field = GaussianField([Source(tuple(a), 0.75, 1.0), Source(tuple(b), 0.95, 1.1)])
    found = _fit(field(GRID.points), known=[a])
    assert len(found) == 1
    assert np.hypot(*(found[0] - b)) < 0.4


@pytest.mark.parametrize("set_name", ["hard4", "hard6", "paper7"])
def test_every_source_of_a_set_is_recovered_from_the_true_field(set_name: str) -> None:
    """On each map of the set (every third trial: the start groups share maps), the fit
    of the noise-free field has one source within the found radius of each true one,
    and no other."""
    trials = range(0, 30, 3) if set_name.startswith("hard") else range(10)
    for trial in trials:
        sc = paper_trial(set_name, trial)
        truth = np.array([s.position for s in sc.sources])
        found = _fit(sc.field()(GRID.points))
        assert len(found) == len(truth), (trial, found)
        assert np.all(_nearest(truth, found) < 0.4), trial


def test_nothing_is_estimated_where_the_field_is_below_the_level() -> None:
    weak = GaussianField([Source((5.0, 5.0), 0.85, 0.1)])  # peak 0.019 < 0.03
    assert len(_fit(weak(GRID.points))) == 0
    assert len(_fit(np.zeros(GRID.n))) == 0


def test_a_cell_with_no_point_to_fit_has_no_new_source_and_keeps_its_start() -> None:
    """A robot's cell can be too small to hold a subsampled grid point (10 robots: swarm10
    trial 7 crashed here); with no data there is nothing to explain, wherever it started."""
    fit = fit_sources(np.empty((0, 2)), np.empty(0), [(5.0, 5.0)], 0.85, 0.03, BOUNDS,
                      start=np.array([[2.0, 2.0]]))  # fmt: skip
    assert fit.positions.shape == (0, 2) and fit.weights.shape == (0,)
    assert fit.known_weights.tolist() == [0.0]


@pytest.mark.slow
def test_dias_plus_finds_a_ridge_that_dias_seeks_in_vain() -> None:
    """hard4 trial 22: three sources in a row make one ridge.  DIAS seeks its top, which is
    more than the found radius from each source, stalls, and seeks the next bump of the
    same ridge; DIAS+ seeks the estimated sources and declares all three."""
    sc = paper_trial("hard4", 22)
    ridge = {0, 1, 2}  # the three sources 1.6-1.9 m apart
    plus = simulate(sc, policy="dias_plus", max_iters=150)
    assert plus["all_found"]
    dias = simulate(sc, policy="dias", max_iters=150)
    missed = {i for i, s in enumerate(dias["sources"]) if s["found_at"] is None}
    assert missed and missed <= ridge


def test_a_source_the_data_cannot_pin_down_is_dropped_not_sent_off_the_map() -> None:
    """Only a patch of the map holds data; a start far outside it has nothing to fit, and
    least squares would fling it off the map with an absurd weight (a value that then
    hangs on rounding).  It is dropped; the real source in the patch is kept."""
    patch = GRID.points[np.all((GRID.points >= 2.0) & (GRID.points <= 4.5), axis=1)]
    values = GaussianField([Source((3.0, 3.0), 0.85, 1.0)])(patch)
    fit = fit_sources(patch, values, np.empty((0, 2)), 0.85, 0.03, BOUNDS,
                      start=np.array([[3.2, 3.1], [9.9, 0.1], [0.1, 9.9]]))  # fmt: skip
    assert len(fit.positions) == 1 and np.hypot(*(fit.positions[0] - [3.0, 3.0])) < 0.05
    assert np.all(fit.peaks(0.85) <= 4.0 * values.max())


_REFINE_REPEATEDLY = """
import sys, numpy as np
from agent.estimate.mixture import _refine
data = np.load(sys.argv[1])
args = [data[k] for k in ("points", "values", "known", "known_w", "pos", "w")]
rest = [float(data["variance"]), data["lo"], data["hi"]]
ballast = []
for i in range(100):
    ballast.append(np.empty((7 * i) % 97 + 1))  # moves where the next arrays land
    kw, p, nw = _refine(*[a.copy() for a in args], *rest)
    print((kw.tobytes() + p.tobytes() + nw.tobytes()).hex())
"""


@pytest.mark.processes
def test_a_fit_is_a_function_of_its_inputs_whatever_lies_beside_them_in_memory() -> None:
    """The refinement of one fit from a varied-width run (tests/data/mixture-refine.npz),
    100 times in each of four processes whose heaps differ (glibc's MALLOC_PERTURB_ fills
    fresh memory differently): one answer, bit for bit.  scipy's MINPACK
    Levenberg-Marquardt, used here before, gave two: it reads one element past its
    Jacobian (docs/reproducibility.md)."""
    answers = set()
    for perturb in ("0", "1", "85", "170"):
        out = subprocess.run(
            [sys.executable, "-c", _REFINE_REPEATEDLY, str(ROOT / "tests/data/mixture-refine.npz")],
            capture_output=True, text=True, check=True, cwd=ROOT,
            env={**os.environ, "MALLOC_PERTURB_": perturb, "OPENBLAS_NUM_THREADS": "1"},
        )  # fmt: skip
        lines = out.stdout.split()
        assert len(lines) == 100
        answers.update(lines)
    assert len(answers) == 1
