"""Median decision time per robot-iteration over full paper trials.

    python bench/decision_time.py --set paper3 --trials 0-2

Decision time is the brain's own compute in one iteration (GP fit and
prediction, peaks, EID and its coefficients, the controller, the Voronoi
cell), excluding waiting for messages.  Runs trials one at a time so the
figures are not disturbed by a second worker; BLAS is pinned to one thread.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from threadpoolctl import threadpool_limits

from agent.estimate.gp import GaussianProcess, make_kernel
from agent.estimate.grid import Grid
from dias.sim import simulate
from fieldsim import paper_trial


def compare_with_refitting(result: dict, scenario, repeats: int = 3) -> None:
    """Time one GP update the authors' way (10 restarts, 2500-point predict) against ours."""
    grid = Grid(scenario.map)
    X = np.array(result["trajectories"][0])
    noise = np.random.default_rng(0).normal(0.0, scenario.noise_std, len(X))
    y = scenario.field()(X) + noise  # as measured
    ours, theirs = [], []
    with threadpool_limits(limits=1):
        for _ in range(repeats):
            gp = GaussianProcess().fit(X[:-1], y[:-1])
            t0 = time.perf_counter()
            gp.fit(X, y)
            gp.predict(grid.points, return_std=True)
            ours.append(time.perf_counter() - t0)
            ref = GaussianProcessRegressor(
                make_kernel(gp.settings), n_restarts_optimizer=10, random_state=0
            )
            t0 = time.perf_counter()
            ref.fit(X, y)
            ref.predict(grid.points, return_std=True)
            theirs.append(time.perf_counter() - t0)
    a, b = 1e3 * np.median(ours), 1e3 * np.median(theirs)
    print(
        f"one GP update on {len(X)} samples: warm-started fit + grid predict {a:.1f} ms; "
        f"scikit-learn with 10 restarts + grid predict {b:.1f} ms (x{b / a:.0f})"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--set", default="paper3")
    ap.add_argument("--trials", default="0-2", help="range like 0-2")
    a = ap.parse_args()
    lo, _, hi = a.trials.partition("-")
    per_trial, everything = [], []
    for t in range(int(lo), int(hi or lo) + 1):
        r = simulate(paper_trial(a.set, t))
        ms = np.concatenate([np.asarray(x) for x in r["timing"]["decision_ms"]])
        everything.append(ms)
        per_trial.append(float(np.median(ms)))
        print(
            f"{a.set} trial {t}: {r['iterations']} iterations, {ms.size} robot-iterations, "
            f"decision ms median {np.median(ms):.2f}  p90 {np.percentile(ms, 90):.2f}  "
            f"max {ms.max():.2f}; wall {r['timing']['wall_s']:.1f} s"
        )
        last = (r, paper_trial(a.set, t))
    compare_with_refitting(*last)
    allms = np.concatenate(everything)
    print(
        f"overall median {np.median(allms):.2f} ms per robot-iteration "
        f"(median of trial medians {np.median(per_trial):.2f} ms; "
        f"p90 {np.percentile(allms, 90):.2f})"
    )


if __name__ == "__main__":
    main()
