"""Run DIAS on paper trials and print each trial's iteration count and the mean.

    python bench/paper_trials.py --set paper3 --trials 0-9 --jobs 2

Each trial runs in its own worker process; results are printed in trial order
next to the authors' recorded mean for that set.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor

from agent.settings import Settings
from dias.sim import simulate
from fieldsim import n_trials, paper_trial
from fieldsim.paper import authors_results

AUTHORS_KEY = {"paper3": "3 sources", "paper5": "5 sources", "paper7": "7 sources"}


def _trial_range(text: str, set_name: str) -> list[int]:
    if text == "all":
        return list(range(n_trials(set_name)))
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def _run(args: tuple[str, int, int, list[str], int]) -> tuple[int, dict]:
    set_name, trial, seed, params, max_iters = args
    settings = Settings().with_overrides(params)
    return trial, simulate(
        paper_trial(set_name, trial), settings=settings, seed=seed, max_iters=max_iters
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--set", default="paper3", choices=sorted(AUTHORS_KEY))
    ap.add_argument("--trials", default="0-9", help="a range like 0-9, one trial, or 'all'")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--max-iters", type=int, default=1000)
    ap.add_argument(
        "-p", "--param", action="append", default=[], help="setting override name=value"
    )
    a = ap.parse_args()
    trials = _trial_range(a.trials, a.set)
    started = time.perf_counter()
    jobs = [(a.set, t, a.seed, a.param, a.max_iters) for t in trials]
    with ProcessPoolExecutor(a.jobs) as pool:
        results = dict(pool.map(_run, jobs))
    print(f"DIAS on {a.set}, seed {a.seed}, params {a.param or 'defaults'}")
    print("trial  iterations  all_found  median decision ms")
    for t in trials:
        r = results[t]
        print(
            f"{t:5d}  {r['iterations']:10d}  {r['all_found']!s:>9}  {r['decision_ms_median']:18.2f}"
        )
    its = [results[t]["iterations"] for t in trials]
    sd = statistics.stdev(its) if len(its) > 1 else 0.0
    ref = authors_results()["results"][AUTHORS_KEY[a.set]]["DIAS"]
    print(
        f"mean {statistics.mean(its):.1f} +- {sd:.1f} over {len(its)} trials "
        f"({sum(results[t]['all_found'] for t in trials)}/{len(its)} found all); "
        f"authors: {ref['iterations_mean']} +- {ref['iterations_sd']} over {ref['trials']} trials; "
        f"found rule {results[trials[0]]['found_rule']}; {time.perf_counter() - started:.0f} s",
        file=sys.stdout,
    )


if __name__ == "__main__":
    main()
