"""GMES: Gaussian max-value entropy search (Ma et al. 2023), as the DIAS authors ran it.

The loop of :mod:`agent.policies.held_targets` (shared data, one untrained GP, targets
min-max assigned and held until every robot is within 0.5 m), with the batch
drawn by GMES:

1. ``x*`` = the best of ``candidates`` uniform random points by the UCB
   mu + beta(t) var (the authors' code used the variance), with
   beta = max(0.4, 3 - 0.02 t) as in their GMES script;
2. the batch starts at ``x* + N(0, spread^2 I)`` per robot and climbs, by
   ``steps`` Adam steps of rate ``lr`` clipped to the map, the information the
   batch's observations carry about f(x*), in the Gaussian approximation:
   ``I(A) = c^T (C + noise I)^-1 c`` with c = cov(A, x*) and C = cov(A, A),
   both posterior covariances of the latent field.

The random draws are seeded by (run seed, iteration), so every robot draws the
same ones and the batch needs no messages.  :func:`batch_search` also serves
DIAS_with_GMES (:class:`GmesSeeker`), in a box around DIAS's best peak.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from agent.control.mpc import MpcSettings
from agent.estimate.acquisition import ucb
from agent.estimate.untrained_gp import UntrainedGP, matern52, matern52_and_grad, noisy_gram
from agent.params import non_negative, positive, whole
from agent.policies.held_targets import HeldTargets
from agent.policy import RobotView


@dataclass(frozen=True)
class GmesSettings:
    """The authors' batch-search constants."""

    meanings: ClassVar[dict[str, str]] = {
        "candidates": "GMES: random candidates for x*, the UCB-best point",
        "spread": "GMES: spread of the batch's starting points around x* (m)",
        "steps": "GMES: gradient steps of the information ascent",
        "lr": "GMES: step size of the information ascent",
        "noise": "GMES: measurement noise variance assumed by the information",
        "local": "GMES: samples nearest x* that the information is conditioned on",
    }

    candidates: int = 100
    spread: float = 1.0
    steps: int = 200
    lr: float = 0.01
    noise: float = 0.01
    local: int = 300  # samples nearest x* and the starts that the batch search conditions on

    def __post_init__(self) -> None:
        # up to 10^7 samples: the tests condition on a million to check the batch's limit
        whole("gmes search", 1, 10**7, candidates=self.candidates, local=self.local)
        whole("gmes search", 0, 10**7, steps=self.steps)
        non_negative("gmes search", spread=self.spread, lr=self.lr)
        positive("gmes search", noise=self.noise)


class Information:
    """I(A) = c^T (C + noise I)^-1 c about f(x*), and its gradient in the points A (N x 2).

    The posterior is conditioned on the ``local`` samples nearest to x* and the
    batch's starting points (all samples when there are fewer).  With the 0.69 m
    length scale a sample 4 m away has a kernel weight of 2e-4 and nearer samples
    screen it, so the batch hardly depends on far data (``tests/test_agent/test_gmes.py``
    compares with the full posterior); the cap keeps each of the 200 steps
    O(local^2) however much data the team shares.

    With m = (C + noise I)^-1 c, the gradient for point a_i is
    2 m_i [d c_i - sum_k m_k d_1 C_ik], where the posterior covariance's derivative
    in its first argument is d_1 k(a, b) - G_a^T K^-1 k(X, b), G_a = d k(X, a) / d a.
    """

    def __init__(
        self,
        X: np.ndarray,
        x_star: np.ndarray,
        noise: float,
        local: int,
        near: np.ndarray,
        jitter: float = 1e-10,
    ) -> None:
        self.x_star = np.asarray(x_star, dtype=float).reshape(2)
        if len(X) > local:
            anchors = np.vstack([self.x_star[None], np.asarray(near, dtype=float).reshape(-1, 2)])
            d2 = np.min(np.sum((X[:, None, :] - anchors[None]) ** 2, axis=2), axis=1)
            X = X[np.sort(np.argsort(d2, kind="stable")[:local])]
        self.X = X
        self.noise = noise
        K = noisy_gram(X, jitter)
        self.Kinv = cho_solve(cho_factor(K, lower=True), np.eye(len(X))) if len(X) else K
        self.beta_star = self.Kinv @ matern52(X, self.x_star[None])[:, 0]

    def __call__(self, A: np.ndarray) -> tuple[float, np.ndarray]:
        kXA, G = matern52_and_grad(A, self.X)  # (N, n), (N, n, 2)
        k_star, g_star = matern52_and_grad(A, self.x_star[None])
        kAA, gAA = matern52_and_grad(A, A)
        P = kXA @ self.Kinv  # rows: K^-1 k(X, a_i)
        c = k_star[:, 0] - kXA @ self.beta_star
        C = kAA - kXA @ P.T
        m = np.linalg.solve(C + self.noise * np.eye(len(A)), c)
        u = P.T @ m  # K^-1 k(X, A) m
        data = np.einsum("ind,n->id", G, self.beta_star - u)
        own = g_star[:, 0, :] - np.einsum("k,ikd->id", m, gAA)
        return float(c @ m), 2.0 * m[:, None] * (own - data)


def adam_ascent(
    objective, A: np.ndarray, lo: np.ndarray, hi: np.ndarray, steps: int, lr: float
) -> np.ndarray:
    """Maximise ``objective(A) -> (value, grad)`` by Adam (PyTorch's defaults), clipping
    every step to the box [lo, hi] as the authors did."""
    b1, b2, eps = 0.9, 0.999, 1e-8
    A = np.clip(np.asarray(A, dtype=float).copy(), lo, hi)
    m1 = np.zeros_like(A)
    m2 = np.zeros_like(A)
    for k in range(1, steps + 1):
        _, g = objective(A)
        g = -g  # Adam minimises
        m1 = b1 * m1 + (1 - b1) * g
        m2 = b2 * m2 + (1 - b2) * g * g
        step = lr * (m1 / (1 - b1**k)) / (np.sqrt(m2 / (1 - b2**k)) + eps)
        A = np.clip(A - step, lo, hi)
    return A


def batch_search(
    gp: UntrainedGP,
    rng: np.random.Generator,
    box: tuple[np.ndarray, np.ndarray],
    bounds: tuple[np.ndarray, np.ndarray],
    size: int,
    beta: float,
    settings: GmesSettings,
) -> tuple[np.ndarray, np.ndarray]:
    """x* (the UCB best of random candidates in ``box``) and the batch of ``size`` points
    around it that carries the most information about f(x*), clipped to ``bounds``."""
    cands = rng.uniform(*box, size=(settings.candidates, 2))
    mu, sd = gp.predict(cands, return_std=True)
    x_star = cands[int(np.argmax(ucb(mu, sd, beta, "var")))]
    if size > 1:
        start = x_star + settings.spread * rng.standard_normal((size, 2))
    else:  # the authors' single-robot search starts at x* itself
        start = x_star[None, :]
    batch = adam_ascent(
        Information(gp.X, x_star, settings.noise, settings.local, start, gp.settings.jitter),
        start,
        *bounds,
        settings.steps,
        settings.lr,
    )
    return x_star, batch


def draw_rng(*key: int) -> np.random.Generator:
    """A generator keyed by (run seed, iteration, ...): robots building it from the same
    key make the same draws, and a run stays a pure function of its seed."""
    return np.random.default_rng(list(key))


class GmesPolicy(HeldTargets):
    """Centralised batch max-value entropy search over the whole map."""

    name = "gmes"

    def __init__(
        self,
        *,
        beta0: float = 3.0,
        beta_decay: float = 0.02,
        beta_min: float = 0.4,
        search: GmesSettings = GmesSettings(),
        reach_radius: float = 0.5,
        mpc: MpcSettings = MpcSettings(),
    ) -> None:
        super().__init__(
            beta0=beta0,
            beta_decay=beta_decay,
            beta_min=beta_min,
            reach_radius=reach_radius,
            mpc=mpc,
        )
        self.search = search

    def points(self, view: RobotView, t: int, n: int) -> np.ndarray:
        gp = view.model
        assert isinstance(gp, UntrainedGP)
        box = map_box(view)
        rng = draw_rng(view.seed, t)
        return batch_search(gp, rng, box, box, n, self.beta(t), self.search)[1]


def map_box(view: RobotView) -> tuple[np.ndarray, np.ndarray]:
    """The map as (lower corner, upper corner)."""
    (x0, x1), (y0, y1) = view.grid.bounds
    return np.array([x0, y0]), np.array([x1, y1])


class GmesSeeker:
    """DIAS_with_GMES's source-seeking module: GMES in a box around DIAS's potential source.

    As in the authors' combined robot: when DIAS's LCB test finds a peak, x* is
    the UCB best (beta = 3 - 0.0019 t) of random candidates within ``radius`` of
    it, on an untrained GP fitted to this robot's own data set, refined by the
    single-point information ascent.  Everything else is DIAS's (the EID keeps
    the mean term: the paper changes only the target; see docs/baselines.md).
    """

    meanings: ClassVar[dict[str, str]] = {
        "radius": "x* is sought among random candidates within this of DIAS's peak (m)",
        "beta0": "the candidates' UCB coefficient beta0 - beta_decay * t, at t = 0",
        "beta_decay": "how fast that coefficient falls per iteration",
    }

    name = "gmes"

    def __init__(
        self,
        *,
        radius: float = 1.0,
        beta0: float = 3.0,
        beta_decay: float = 0.0019,
        search: GmesSettings = GmesSettings(),
    ) -> None:
        positive("gmes seeker", radius=radius)
        non_negative("gmes seeker", beta0=beta0, beta_decay=beta_decay)
        self.radius = radius
        self.beta0 = beta0
        self.beta_decay = beta_decay
        self.search = search
        self.gp = UntrainedGP()

    def propose(self, view: RobotView, t: int, peak: np.ndarray | None) -> np.ndarray | None:
        if peak is None:
            return None
        self.gp.fit(view.X, view.y)
        lo, hi = map_box(view)
        box = (np.maximum(peak - self.radius, lo), np.minimum(peak + self.radius, hi))
        rng = draw_rng(view.seed, t, view.id)
        beta = self.beta0 - self.beta_decay * t
        return batch_search(self.gp, rng, box, (lo, hi), 1, beta, self.search)[1][0]
