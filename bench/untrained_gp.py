"""How much the incremental untrained GP saves: one DoSS trial with it and without it.

    python bench/untrained_gp.py --set paper3 --trial 0

Runs the same DoSS trial twice in this process: with ``UntrainedGP`` (the
factor and the grid solve grown by blocks) and with the plain ``GaussianProcess``
holding the same fixed kernel, which refactorises and re-predicts from scratch
each iteration.  Prints the iterations and wall time of each, and their ratio.
"""

from __future__ import annotations

import argparse
import time

from agent.estimate.gp import GaussianProcess
from agent.estimate.untrained_gp import untrained_kernel
from agent.policies.doss import DossPolicy
from dias.sim import simulate
from fieldsim import paper_trial


class RefitDoss(DossPolicy):
    """DoSS on the same model, refitted from scratch every iteration."""

    def attach(self, brain) -> None:
        super().attach(brain)
        brain.gp = GaussianProcess(brain.settings.gp, kernel=untrained_kernel())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--set", default="paper3", help="paper3, paper5 or paper7 (default paper3)")
    p.add_argument("--trial", type=int, default=0, help="trial index (default 0)")
    args = p.parse_args()
    walls = {}
    for name, factory in (("incremental", DossPolicy), ("refit", RefitDoss)):
        start = time.perf_counter()
        r = simulate(paper_trial(args.set, args.trial), policy=factory)
        walls[name] = time.perf_counter() - start
        print(f"{name:12s} {r['iterations']:4d} iterations  {walls[name]:6.1f} s", flush=True)
    print(f"refit / incremental: {walls['refit'] / walls['incremental']:.1f}x")


if __name__ == "__main__":
    main()
