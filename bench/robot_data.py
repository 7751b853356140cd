"""What a robot handles as the swarm grows: how far it moves an iteration, and how many
samples its GP is fitted to, on the random maps of bench/scaling.py.

    python bench/robot_data.py                      # 5 and 50 robots, spread starts
    python bench/robot_data.py --top-step 0.25      # robots of a top speed
    python bench/robot_data.py --clustered

Prints, per team size, each map's median step (metres, over every robot's iterations) and
the median over robots of the samples fitted at the last iteration (counted by wrapping
``GaussianProcess.fit``), and the largest of those.  docs/scaling.md reads it.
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
from swarm.cliutil import number


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--robots", type=sizes_of, default="5,50", help="team sizes (%(default)s)")
    ap.add_argument("--maps", type=positive, default=3, help="maps per size (%(default)s)")
    ap.add_argument("--iters", type=positive, default=20, help="iterations (%(default)s)")
    ap.add_argument("--clustered", action="store_true", help="the team starts clustered")
    ap.add_argument("--top-step", type=number(0.0, above=True), metavar="M", help="-p top_step=M")
    args = ap.parse_args()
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
            paths = [np.asarray(p, float) for p in result["trajectories"]]
            steps.append(
                statistics.median(np.concatenate([np.hypot(*np.diff(p, axis=0).T) for p in paths]))
            )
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
