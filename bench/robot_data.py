"""What a robot handles as the swarm grows: how far it moves an iteration, and how many
samples its GP is fitted to, on the random maps of bench/scaling.py.

    python bench/robot_data.py                      # 5 and 50 robots, spread starts
    python bench/robot_data.py --top-step 0.25      # robots of a top speed
    python bench/robot_data.py --clustered
    python bench/robot_data.py --sets paper3,paper5,paper7 --trials 4   # the paper's robot

Prints, per team size, each map's median step (metres, over every robot's iterations) and
the median over robots of the samples fitted at the last iteration (counted by wrapping
``GaussianProcess.fit``), and the largest of those.  With ``--sets``, the steps of whole
runs of those named sets' trials instead (to the end, at most 300 iterations): their
median, 95th and 99th percentile and longest, the lengths a top speed would have to
leave alone for those runs to stay as they are.  docs/scaling.md reads it.
"""

from __future__ import annotations

import argparse
import math
import statistics

import numpy as np
from scaling import positive, sizes_of, team_map

from agent.estimate import gp
from agent.settings import Settings
from dias.sim import simulate
from fieldsim import SETS, n_trials, paper_trial
from swarm.cliutil import number


def steps_of(result: dict) -> np.ndarray:
    """Every robot's step lengths of a run, metres."""
    paths = [np.asarray(p, float) for p in result["trajectories"]]
    return np.concatenate([np.hypot(*np.diff(p, axis=0).T) for p in paths])


def named_sets(text: str) -> list[str]:
    """``--sets``: names of scenario sets, comma separated."""
    names = [name.strip() for name in text.split(",")]
    unknown = [name for name in names if name not in SETS]
    if unknown:
        raise argparse.ArgumentTypeError(f"unknown set {unknown[0]!r} (sets: {', '.join(SETS)})")
    return names


def whole_runs(sets: list[str], trials: int, settings: Settings) -> None:
    """The step lengths of whole runs of named sets' trials 0..trials-1."""
    every = []
    for name in sets:
        steps = [
            steps_of(simulate(paper_trial(name, t), settings=settings, max_iters=300))
            for t in range(trials)
        ]
        every.extend(steps)
        print(f"{name}: " + _summary(np.concatenate(steps)), flush=True)
    print("all: " + _summary(np.concatenate(every)))


def _summary(steps: np.ndarray) -> str:
    p50, p95, p99 = np.percentile(steps, [50, 95, 99])
    return f"step median {p50:.2f} m, 95% {p95:.2f}, 99% {p99:.2f}, longest {steps.max():.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--robots", type=sizes_of, default="5,50", help="team sizes (%(default)s)")
    ap.add_argument("--maps", type=positive, default=3, help="maps per size (%(default)s)")
    ap.add_argument("--iters", type=positive, default=20, help="iterations (%(default)s)")
    ap.add_argument("--clustered", action="store_true", help="the team starts clustered")
    ap.add_argument("--top-step", type=number(0.0, above=True), metavar="M", help="-p top_step=M")
    ap.add_argument("--sets", type=named_sets, help="whole runs of these named sets instead")
    ap.add_argument("--trials", type=positive, default=4, help="trials a set (%(default)s)")
    args = ap.parse_args()
    if args.sets:
        for name in args.sets:
            if args.trials > n_trials(name):
                ap.error(f"--trials: {name} has {n_trials(name)} trials, not {args.trials}")
        whole_runs(args.sets, args.trials, Settings(top_step=args.top_step))
        return
    fitted: list[int] = []
    fit = gp.GaussianProcess.fit

    def counting(self, X, y):
        fitted.append(len(y))
        return fit(self, X, y)

    gp.GaussianProcess.fit = counting  # type: ignore[method-assign]
    settings = Settings(top_step=args.top_step)
    for n in args.robots:
        steps, data, largest = [], [], 0
        for seed in range(args.maps):
            fitted.clear()
            scenario = team_map(n, seed, 18.0, 0.6, spread=not args.clustered)
            result = simulate(scenario, settings=settings, max_iters=args.iters, seed=seed)
            steps.append(statistics.median(steps_of(result)))
            data.append(statistics.median(fitted[-n:]))
            largest = max(largest, *fitted[-n:])
        print(
            f"{n:4d} robots, {math.sqrt(18 * n):5.1f} m map: median step "
            + ", ".join(f"{s:.2f}" for s in steps)
            + " m; samples fitted "
            + ", ".join(f"{d:g}" for d in data)
            + f" (largest {largest})",
            flush=True,
        )


if __name__ == "__main__":
    main()
