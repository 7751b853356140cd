"""Which part of DIAS_with_GMES costs iterations: the ascent, the EID, or the box target?

    python bench/dias_gmes_variants.py --set paper5 --trials 30 --jobs 2

Runs DIAS_with_GMES as shipped (200 Adam steps), with one step (what the
authors' loop took), with none (the target is x* itself), and with the mean
term dropped from the EID (as in the authors' combined robot), next to plain
DIAS, on the same trials; prints each variant's mean and sd of the iterations.
About a minute per variant and set on 2 cores.
"""

from __future__ import annotations

import argparse
import statistics
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from agent.policies.dias import DiasPolicy, spread
from agent.policies.gmes import GmesSeeker, GmesSettings
from dias.sim import simulate
from fieldsim import paper_trial


class NoMeanEid(DiasPolicy):
    """The EID of the authors' combined robot: alpha (sqrt(s + gamma) - sqrt(gamma))."""

    def eid(self, brain) -> np.ndarray:
        s, g = brain.settings, self.gamma
        return np.maximum(s.alpha * (np.sqrt(spread(brain.std, s.eid_spread) + g) - np.sqrt(g)), 0)


VARIANTS = {
    "DIAS (the LCB peak)": lambda: DiasPolicy(),
    "DIAS_with_GMES, 200 steps": lambda: DiasPolicy(seeker=GmesSeeker()),
    "1 step": lambda: DiasPolicy(seeker=GmesSeeker(search=GmesSettings(steps=1))),
    "0 steps (target x*)": lambda: DiasPolicy(seeker=GmesSeeker(search=GmesSettings(steps=0))),
    "200 steps, EID without mean": lambda: NoMeanEid(seeker=GmesSeeker()),
}


def _run(args: tuple[str, str, int]) -> int:
    variant, set_name, trial = args
    r = simulate(paper_trial(set_name, trial), policy=VARIANTS[variant])
    return r["iterations"] if r["all_found"] else r["max_iters"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--set", default="paper5", help="paper3, paper5 or paper7 (default paper5)")
    p.add_argument("--trials", type=int, default=30, help="the first N trials (default 30)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    args = p.parse_args()
    with ProcessPoolExecutor(args.jobs) as pool:
        for name in VARIANTS:
            its = list(pool.map(_run, [(name, args.set, t) for t in range(args.trials)]))
            print(
                f"{name:32s} {args.set}: {statistics.mean(its):6.1f} +- "
                f"{statistics.stdev(its):5.1f} over {len(its)} trials",
                flush=True,
            )


if __name__ == "__main__":
    main()
