"""Named bundles of ``-p`` settings: ``--preset authors`` runs DIAS as its authors did.

Every entry is a departure of our defaults from the authors' DIAS runs behind
the paper's Table I, read from their public code (docs/algorithm.md lists
each with its evidence and its measured effect).  A preset expands into
``-p`` assignments before the user's own, so ``--preset authors -p beta=3``
changes one of them.  Departures it cannot express are listed in
:data:`NOT_COVERED`.
"""

from __future__ import annotations

PRESETS: dict[str, dict[str, str]] = {
    "authors": {
        # the GP as scikit-learn fitted it: its default bounds and starts, refitted
        # from scratch every iteration with 10 random restarts, on every sample
        "gp.noise_variance": "0.1",
        "gp.noise_variance_bounds": "1e-5,1e5",
        "gp.signal_variance": "1.0",
        "gp.signal_variance_bounds": "1e-5,1e5",
        "gp.warm_start": "false",
        "gp.random_restarts": "10",
        "gp.max_iter": "15000",
        "gp.max_samples": "0",
        # one hop of plain averaging with the unbounded Voronoi diagram's neighbours
        "consensus_rounds": "1",
        "consensus_weights": "equal",
        "neighbours": "delaunay",
        # DIAS itself
        "tau0": "0.148",  # their counter is one ahead: tau = 0.15 - 0.002 (t + 1)
        "weights": "authors",
        "gamma_update": "after_fit",
        "eid_scaling": "authors",
        "stale_ck": "true",
        "peak_refine": "authors",
        "mpc.horizon": "9",  # their cost leaves the last state unpenalised
    },
}

NOT_COVERED = (
    "robots may leave the map (ours are kept on it, and off-map positions are invalid messages)",
    "samples a robot received are forwarded on (ours hand over only their own)",
    "a peak belongs to the cell of its refined point (ours: of its grid point)",
    "c_k averages the current state and 14 drift states (ours: 15 after the current one)",
    "the ergodic control is rescaled when a component exceeds 1 (ours: its 2-norm)",
    "the MPC's disk is exact (ours: an inscribed 16-gon), and u = 0 when it fails",
    "the random restarts and the measurement noise share one global random stream",
)


def preset_assignments(name: str | None) -> list[str]:
    """The preset's ``name=value`` strings (none for no preset); ValueError if unknown."""
    if name is None:
        return []
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r} (choose from {', '.join(PRESETS)})")
    return [f"{k}={v}" for k, v in PRESETS[name].items()]
