"""Seeded random scenarios, for testing beyond the paper's fixed set."""

from __future__ import annotations

import math
import numbers

import numpy as np

from fieldsim.models.gaussian import Source
from fieldsim.scenario import Scenario, ScenarioError

__all__ = ["random_scenario"]

_MAX_TRIES = 10_000
_MIN_ROBOT_GAP = 0.5
DEFAULT_MAP_SIZE = 10.0
DEFAULT_START_RADIUS = 1.5


def _check_int(value: object, what: str, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < lo:
        raise ScenarioError(f"{what} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _check_num(value: object, what: str, lo: float, *, strict: bool = False) -> float:
    ok = not isinstance(value, bool) and isinstance(value, numbers.Real)
    v = float(value) if ok else math.nan  # type: ignore[arg-type]
    if not math.isfinite(v) or v < lo or (strict and v == lo):
        op = ">" if strict else ">="
        raise ScenarioError(f"{what} must be a finite number {op} {lo:g}, got {value!r}")
    return v


def _check_range(value: object, what: str) -> tuple[float, float]:
    try:
        lo, hi = value  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ScenarioError(f"{what} must be a pair (low, high), got {value!r}") from None
    lo = _check_num(lo, f"{what} low", 0.0, strict=True)
    hi = _check_num(hi, f"{what} high", 0.0, strict=True)
    if lo > hi:
        raise ScenarioError(f"{what} must have low <= high, got ({lo:g}, {hi:g})")
    return lo, hi


def random_scenario(
    n_sources: int,
    seed: int,
    n_robots: int = 3,
    *,
    map_size: float = DEFAULT_MAP_SIZE,
    min_separation: float = 2.0,
    margin: float = 1.5,
    variance_range: tuple[float, float] = (0.8, 0.97),
    weight_range: tuple[float, float] = (1.0, 1.1),
    start_cluster: float = DEFAULT_START_RADIUS,
    noise_std: float = 0.001,
    found_radius: float = 0.4,
) -> Scenario:
    """A reproducible random scenario: separated sources and a clustered team start.

    Sources are uniform in [margin, map_size - margin]^2, pairwise >= min_separation
    apart (rejection sampling). Robots start within ``start_cluster`` m of a random
    centre, >= 0.5 m apart, like the paper's corner starts. Same arguments, same scenario.
    """
    n_sources = _check_int(n_sources, "n_sources", 1)
    seed = _check_int(seed, "seed", 0)
    n_robots = _check_int(n_robots, "n_robots", 1)
    map_size = _check_num(map_size, "map_size", 0.0, strict=True)
    min_separation = _check_num(min_separation, "min_separation", 0.0)
    margin = _check_num(margin, "margin", 0.0)
    if 2 * margin >= map_size:
        raise ScenarioError(f"margin {margin:g} leaves no room on a {map_size:g} m map")
    v_lo, v_hi = _check_range(variance_range, "variance_range")
    w_lo, w_hi = _check_range(weight_range, "weight_range")
    start_cluster = _check_num(start_cluster, "start_cluster", 0.0)

    rng = np.random.default_rng(seed)
    lo, hi = margin, map_size - margin
    positions: list[np.ndarray] = []
    for _ in range(_MAX_TRIES):
        if len(positions) == n_sources:
            break
        p = rng.uniform(lo, hi, size=2)
        if all(np.hypot(*(p - q)) >= min_separation for q in positions):
            positions.append(p)
    if len(positions) < n_sources:
        raise ScenarioError(
            f"could not place {n_sources} sources {min_separation:g} m apart in "
            f"[{lo:g}, {hi:g}]^2 after {_MAX_TRIES} tries"
        )
    variances = rng.uniform(v_lo, v_hi, size=n_sources)
    weights = rng.uniform(w_lo, w_hi, size=n_sources)
    sources = tuple(
        Source((float(p[0]), float(p[1])), float(v), float(w))
        for p, v, w in zip(positions, variances, weights, strict=True)
    )

    starts = _cluster_starts(rng, n_robots, map_size, start_cluster)
    return Scenario(
        map=((0.0, map_size), (0.0, map_size)),
        noise_std=noise_std,
        found_radius=found_radius,
        sources=sources,
        robot_starts=starts,
        name=f"random-{n_sources}-s{seed}",
    )


def _cluster_starts(
    rng: np.random.Generator, n: int, map_size: float, radius: float
) -> tuple[tuple[float, float], ...]:
    """Robots within ``radius`` of a random centre, on the map, >= 0.5 m apart."""
    for _ in range(100):  # a bad centre (e.g. a corner with many robots) gets retried
        centre = rng.uniform(0.0, map_size, size=2)
        pts: list[np.ndarray] = []
        for _ in range(_MAX_TRIES // 10):
            if len(pts) == n:
                return tuple((float(p[0]), float(p[1])) for p in pts)
            r = radius * math.sqrt(rng.uniform())  # uniform over the disc
            a = rng.uniform(0.0, 2 * math.pi)
            p = centre + r * np.array([math.cos(a), math.sin(a)])
            if not (0.0 <= p[0] <= map_size and 0.0 <= p[1] <= map_size):
                continue
            if all(np.hypot(*(p - q)) >= _MIN_ROBOT_GAP for q in pts):
                pts.append(p)
        if len(pts) == n:
            return tuple((float(p[0]), float(p[1])) for p in pts)
    raise ScenarioError(
        f"could not place {n} robot starts {_MIN_ROBOT_GAP:g} m apart within "
        f"{radius:g} m of a centre (a larger start radius, dias-sim --start-radius, holds them)"
    )
