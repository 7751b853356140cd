"""Tests for the cosine Fourier basis used by the ergodic metric.

References: Gauss-Legendre quadrature for the Gram matrix, central finite
differences for the gradients, hand-computed projections and weights.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

from agent.control.basis import CosineBasis, density_coefficients
from agent.estimate.grid import Grid


def _gauss_legendre_2d(lengths: tuple[float, float], nodes: int = 60):
    """Tensor Gauss-Legendre nodes and weights on [0, L1] x [0, L2]."""
    t, w = leggauss(nodes)
    x1, w1 = 0.5 * lengths[0] * (t + 1.0), 0.5 * lengths[0] * w
    x2, w2 = 0.5 * lengths[1] * (t + 1.0), 0.5 * lengths[1] * w
    g1, g2 = np.meshgrid(x1, x2, indexing="ij")
    W = np.outer(w1, w2).ravel()
    return np.column_stack([g1.ravel(), g2.ravel()]), W


def _index(basis: CosineBasis, k1: int, k2: int) -> int:
    i = k1 * basis.modes + k2
    assert tuple(basis.k[i]) == (k1, k2)
    return i


@pytest.mark.parametrize("lengths", [(1.0, 1.0), (2.0, 3.0)])
def test_normalised_basis_is_orthonormal(lengths: tuple[float, float]) -> None:
    basis = CosineBasis(modes=10, lengths=lengths)
    pts, W = _gauss_legendre_2d(lengths)
    F = basis.values(pts)
    gram = F.T @ (W[:, None] * F)
    np.testing.assert_allclose(gram, np.eye(len(basis.k)), atol=1e-10)


@pytest.mark.parametrize("lengths", [(1.0, 1.0), (2.0, 3.0)])
def test_unnormalised_gram_closed_form(lengths: tuple[float, float]) -> None:
    basis = CosineBasis(modes=10, lengths=lengths, normalise=False)
    np.testing.assert_array_equal(basis.h, 1.0)
    pts, W = _gauss_legendre_2d(lengths)
    F = basis.values(pts)
    gram = F.T @ (W[:, None] * F)
    # int_0^L cos^2(k pi x / L) dx = L for k = 0, L / 2 otherwise
    L1, L2 = lengths
    expected = np.array(
        [
            (L1 if k1 == 0 else L1 / 2) * (L2 if k2 == 0 else L2 / 2)
            for k1, k2 in basis.k.astype(int)
        ]
    )
    np.testing.assert_allclose(np.diag(gram), expected, atol=1e-10)
    # pattern L1 L2 (1, 1/2, 1/4) by the number of non-zero indices
    nonzero = (basis.k > 0).sum(axis=1)
    np.testing.assert_allclose(expected, L1 * L2 * np.array([1.0, 0.5, 0.25])[nonzero])
    np.testing.assert_allclose(gram - np.diag(np.diag(gram)), 0.0, atol=1e-10)


def test_mode_indices() -> None:
    basis = CosineBasis(modes=4)
    assert basis.k.shape == (16, 2)
    assert {tuple(k) for k in basis.k.astype(int)} == {(a, b) for a in range(4) for b in range(4)}
    # k1 varies slowest
    np.testing.assert_array_equal(basis.k[:4, 0], 0.0)
    np.testing.assert_array_equal(basis.k[:4, 1], np.arange(4))


@pytest.mark.parametrize("normalise", [True, False])
@pytest.mark.parametrize("lengths", [(1.0, 1.0), (2.0, 3.0)])
def test_gradients_match_central_differences(normalise: bool, lengths) -> None:
    basis = CosineBasis(modes=8, lengths=lengths, normalise=normalise)
    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 1.0, (20, 2)) * np.asarray(lengths)
    eps = 1e-6
    fd = np.empty((len(x), len(basis.k), 2))
    for d in range(2):
        e = np.zeros(2)
        e[d] = eps
        fd[:, :, d] = (basis.values(x + e) - basis.values(x - e)) / (2 * eps)
    g = basis.gradients(x)
    assert g.shape == fd.shape
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6)


def _shape_density(points: np.ndarray) -> np.ndarray:
    return 1.0 + 0.5 * np.cos(np.pi * points[:, 0]) * np.cos(2 * np.pi * points[:, 1])


def _analytic_coefficients(basis: CosineBasis) -> np.ndarray:
    """Projection of p = 1 + 0.5 cos(pi x) cos(2 pi y) (integral 1) on the unit square.

    c_(0,0) = int p / h_0, c_(1,2) = 0.5 * (1/2)(1/2) / h_(1,2) = 0.125 / h_(1,2),
    every other coefficient is zero by orthogonality.
    """
    c = np.zeros(len(basis.k))
    c[_index(basis, 0, 0)] = 1.0 / basis.h[_index(basis, 0, 0)]
    c[_index(basis, 1, 2)] = 0.125 / basis.h[_index(basis, 1, 2)]
    return c


@pytest.mark.parametrize("normalise", [True, False])
def test_coefficients_on_cell_centres_are_exact(normalise: bool) -> None:
    # cosines with k < 2N sum to zero over N cell centres (DCT-II orthogonality),
    # so the midpoint rule is exact here
    basis = CosineBasis(modes=6, normalise=normalise)
    n = 64
    c = (np.arange(n) + 0.5) / n
    gx, gy = np.meshgrid(c, c)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    coef = density_coefficients(
        _shape_density(pts) * 7.3, basis.values(pts)
    )  # scale is normalised away
    np.testing.assert_allclose(coef, _analytic_coefficients(basis), atol=1e-12)


def test_coefficients_on_decision_grid() -> None:
    # the project's grid includes both edges: the plain sum is off by O(1/N)
    basis = CosineBasis(modes=6)
    grid = Grid(bounds=((0.0, 1.0), (0.0, 1.0)), size=100)
    coef = density_coefficients(_shape_density(grid.points), basis.values(grid.points))
    np.testing.assert_allclose(coef, _analytic_coefficients(basis), atol=4.0 / grid.size)
    # and it converges: a finer grid is closer
    fine = Grid(bounds=((0.0, 1.0), (0.0, 1.0)), size=300)
    coef_fine = density_coefficients(_shape_density(fine.points), basis.values(fine.points))
    err = np.abs(coef - _analytic_coefficients(basis)).max()
    err_fine = np.abs(coef_fine - _analytic_coefficients(basis)).max()
    assert err_fine < 0.5 * err


def test_coefficients_of_zero_density_are_uniform() -> None:
    basis = CosineBasis(modes=4)
    n = 32
    c = (np.arange(n) + 0.5) / n
    gx, gy = np.meshgrid(c, c)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    coef = density_coefficients(np.zeros(len(pts)), basis.values(pts))
    expected = np.zeros(len(basis.k))
    expected[0] = 1.0
    np.testing.assert_allclose(coef, expected, atol=1e-12)


def test_weights_by_hand() -> None:
    basis = CosineBasis(modes=10)
    raw = CosineBasis(modes=10, normalise=False)
    paper = basis.weights("paper")
    np.testing.assert_array_equal(basis.weights(), paper)  # "paper" is the default
    np.testing.assert_array_equal(raw.weights("paper"), paper)  # independent of h_k
    authors, authors_raw = basis.weights("authors"), raw.weights("authors")
    # (k1, k2): paper (1 + |k|^2)^-1.5, authors exp(-0.8 |k|), and the factor
    # (h_k / h_0)^2 = 1, 1/2, 1/4 that carries the authors' weights (meant for
    # unnormalised cosines) over to the orthonormal basis
    cases = {
        (0, 0): (1.0, 1.0, 1.0),
        (1, 0): (2.0**-1.5, np.exp(-0.8), 0.5),
        (0, 2): (5.0**-1.5, np.exp(-1.6), 0.5),
        (1, 1): (3.0**-1.5, np.exp(-0.8 * np.sqrt(2.0)), 0.25),
        (3, 4): (26.0**-1.5, np.exp(-4.0), 0.25),
        (9, 9): (163.0**-1.5, np.exp(-0.8 * 9 * np.sqrt(2.0)), 0.25),
    }
    for (k1, k2), (p, a, factor) in cases.items():
        i = _index(basis, k1, k2)
        assert paper[i] == pytest.approx(p, rel=1e-14)
        assert authors_raw[i] == pytest.approx(a, rel=1e-14)
        assert authors[i] == pytest.approx(a * factor, rel=1e-14)
    with pytest.raises(ValueError):
        basis.weights("other")


def test_authors_weights_reproduce_unnormalised_metric() -> None:
    """sum exp(-0.8|k|) (c_k - I_k)^2 with unnormalised cosines equals the
    normalised basis's metric with its ``authors`` weights."""
    rng = np.random.default_rng(1)
    basis, raw = CosineBasis(modes=8), CosineBasis(modes=8, normalise=False)
    traj = rng.uniform(0.0, 1.0, (40, 2))
    pts = rng.uniform(0.0, 1.0, (500, 2))
    density = rng.uniform(0.0, 1.0, 500)
    k1, k2 = raw.k.T
    cos = np.cos(np.pi * k1 * traj[:, :1]) * np.cos(np.pi * k2 * traj[:, 1:])
    dens_cos = np.cos(np.pi * k1 * pts[:, :1]) * np.cos(np.pi * k2 * pts[:, 1:])
    c_raw, i_raw = cos.mean(axis=0), density @ dens_cos / density.sum()
    expected = float((np.exp(-0.8 * np.hypot(k1, k2)) * (c_raw - i_raw) ** 2).sum())
    c = basis.values(traj).mean(axis=0)
    i = density_coefficients(density, basis.values(pts))
    got = float((basis.weights("authors") * (c - i) ** 2).sum())
    assert got == pytest.approx(expected, rel=1e-12)
