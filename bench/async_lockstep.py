"""Asynchronous against lockstep DIAS, in process: iterations and consensus disagreement.

    python bench/async_lockstep.py                       # paper3/5/7 and swarm10, 10 trials
    python bench/async_lockstep.py --sets paper3 --trials 3 --slowed 2:3

Runs each trial of each set twice, ``--sync lockstep`` and ``--sync async`` (seeded
schedule, agent.schedule), with the same policy, seed and cap, and prints per set the mean
iterations to find every source (a trial that misses one counts at the cap), how many
found all, their ratio, and the mean disagreement: over the iterations of a run, the RMS
distance of the vectors the robots act on after gossip (each robot's latest, in async) from
their mean, over the RMS norm of that mean.  Lockstep's t_c = 5 rounds reach almost exact
agreement on a connected graph, so its disagreement is near 0.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from agent.schedule import TICKS
from agent.settings import Settings
from dias.sim import simulate_with_log
from fieldsim.paper import paper_trial


def disagreement(after: dict[int, dict[int, np.ndarray]], ticks: int) -> float:
    """Mean over iterations of the relative RMS spread of the robots' vectors."""
    latest: dict[int, np.ndarray] = {}
    per_iteration: dict[int, float] = {}
    for t in sorted(after):
        latest.update(after[t])
        vectors = [v for v in latest.values() if v.size == next(iter(latest.values())).size]
        if len(vectors) < 2:
            continue
        x = np.array(vectors)
        mean = x.mean(axis=0)
        norm = float(np.sqrt(np.mean(mean**2)))
        if norm > 0:
            per_iteration[t // ticks] = float(np.sqrt(np.mean((x - mean) ** 2))) / norm
    return statistics.mean(per_iteration.values()) if per_iteration else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", default="paper3,paper5,paper7,swarm10")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--max-iters", type=int, default=300)
    ap.add_argument("--policy", default="dias")
    ap.add_argument("--slowed", default="", help="async: ROBOT:FACTOR,... (default none)")
    args = ap.parse_args()
    began = time.perf_counter()
    rows = []
    for name in args.sets.split(","):
        runs: dict[str, list[tuple[int, bool, float]]] = {"lockstep": [], "async": []}
        for trial in range(args.trials):
            scenario = paper_trial(name, trial)
            for sync in runs:
                settings = Settings(sync=sync, slowed=args.slowed if sync == "async" else "")
                result, log = simulate_with_log(
                    scenario, policy=args.policy, max_iters=args.max_iters, seed=trial,
                    settings=settings,
                )  # fmt: skip
                d = disagreement(log.consensus.after, TICKS if sync == "async" else 1)
                runs[sync].append((result["iterations"], result["all_found"], d))
            lock, asyn = runs["lockstep"][-1], runs["async"][-1]
            print(f"{name} trial {trial}: lockstep {lock[0]}, async {asyn[0]}", flush=True)
        rows.append((name, runs))
    took = time.perf_counter() - began
    print(f"\n{args.policy}, {args.trials} trials a set, cap {args.max_iters}, "
          f"async slowed {args.slowed or 'none'} ({took:.0f} s)")  # fmt: skip
    print("| set | lockstep iterations | async iterations | async / lockstep | "
          "all found (lockstep, async) | disagreement (lockstep, async) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for name, runs in rows:
        lock = [r[0] for r in runs["lockstep"]]
        asyn = [r[0] for r in runs["async"]]
        found = [sum(r[1] for r in runs[s]) for s in runs]
        dis = [statistics.mean(r[2] for r in runs[s]) for s in runs]
        print(
            f"| {name} | {statistics.mean(lock):.1f} | {statistics.mean(asyn):.1f} | "
            f"x{statistics.mean(asyn) / statistics.mean(lock):.2f} | {found[0]}, {found[1]} | "
            f"{dis[0]:.3f}, {dis[1]:.3f} |"
        )


if __name__ == "__main__":
    main()
