"""Probe: which decisions sit on a knife edge, where a last-bit change flips them at once?

``python bench/knife_edges.py [--policy dias_plus] [--trials paper3:0-4,hard4:0-2]
[--at 5,15,25]`` runs each trial as it is, then again with robot 0's x position moved by
one unit in the last place (``numpy.nextafter``) before each iteration of ``--at``, and
compares the two runs iteration by iteration.  For each pair it prints the first iteration
where anything discrete differs (a robot's mode, its Voronoi cell, the declared sources,
or its target: None against a point, or a point moved far more than the paths) and how
far apart the paths were then.  A discrete flip while the paths are
still within 1e-9 m is a knife edge: the decision depended on the last bits.  A flip
after the difference has grown to millimetres is the closed loop's own sensitivity, which
no tolerance removes.  It ends with the count of each kind and the median iterations a
last-bit difference takes to flip something.
"""

from __future__ import annotations

import argparse
import statistics
import sys

import numpy as np

from agent.brain import Brain
from dias.sim import simulate
from fieldsim import paper_trial

KNIFE_M = 1e-9
"""Paths closer than this when a decision flips: the flip came from the last bits."""


def record(set_name: str, trial: int, policy: str, nudge_at: int | None) -> list[dict]:
    """Per iteration, per robot: position, mode, target, cell and the known sources."""
    rows: dict[tuple[int, int], dict] = {}
    original = Brain.iterate

    async def iterate(self: Brain, t: int) -> bool:
        if t == nudge_at and self.id == 0:
            self.state[0] = np.nextafter(self.state[0], np.inf)
        done = await original(self, t)
        rows[(t, self.id)] = {
            "position": self.position.copy(),
            "mode": self.mode,
            "cell": self.cell.tobytes(),
            "known": sorted(self.known),
        }
        return done

    Brain.iterate = iterate  # type: ignore[method-assign]
    try:
        result = simulate(paper_trial(set_name, trial), policy=policy, max_iters=300)
    finally:
        Brain.iterate = original  # type: ignore[method-assign]
    n = len(result["trajectories"])
    out = []
    for t in range(result["iterations_run"]):
        row = {r: rows.get((t, r)) for r in range(n)}
        for r in range(n):
            if row[r] is not None:
                targets = result["targets"][r]
                row[r]["target"] = targets[t] if t < len(targets) else None
        out.append(row)
    return out


def first_flip(a: list[dict], b: list[dict]) -> tuple[int, str, float] | None:
    """(iteration, what flipped, how far apart the paths were then), or None."""
    for t, (ra, rb) in enumerate(zip(a, b, strict=False)):
        gap = max(
            float(np.max(np.abs(ra[r]["position"] - rb[r]["position"])))
            for r in ra
            if ra[r] is not None and rb.get(r) is not None
        )
        for r in ra:
            if ra[r] is None or rb.get(r) is None:
                continue
            for what in ("mode", "cell", "known"):
                if ra[r][what] != rb[r][what]:
                    return t, f"robot {r}'s {what}", gap
            ta, tb = ra[r]["target"], rb[r]["target"]
            if (ta is None) != (tb is None) or (
                ta is not None and np.max(np.abs(np.subtract(ta, tb))) > 1e3 * gap + KNIFE_M
            ):  # another target, not the same one moved with the path
                jump = (
                    "None against a point"
                    if (ta is None) != (tb is None)
                    else (f"moved {np.max(np.abs(np.subtract(ta, tb))):.2g} m")
                )
                return t, f"robot {r}'s target ({jump})", gap
    return None


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy", default="dias")
    p.add_argument("--trials", default="paper3:0-4")
    p.add_argument("--at", default="5,15,25")
    args = p.parse_args()
    ats = [int(x) for x in args.at.split(",")]
    kinds: dict[str, int] = {}
    delays, knives = [], 0
    for spec in args.trials.split(","):
        set_name, _, span = spec.partition(":")
        lo, _, hi = span.partition("-")
        for trial in range(int(lo), int(hi or lo) + 1):
            base = record(set_name, trial, args.policy, None)
            for at in ats:
                flip = first_flip(base, record(set_name, trial, args.policy, at))
                if flip is None:
                    print(f"{set_name}/{trial} nudged at {at}: nothing discrete flipped")
                    continue
                t, what, gap = flip
                knife = gap < KNIFE_M
                knives += knife
                kind = what.split("'s ")[1].split(" (")[0]
                kinds[kind] = kinds.get(kind, 0) + 1
                delays.append(t - at)
                print(
                    f"{set_name}/{trial} nudged at {at}: {what} flipped at {t} "
                    f"({t - at} later), paths {gap:.2g} m apart{'  <- knife edge' if knife else ''}"
                )
    if delays:
        print(
            f"{len(delays)} flips: {kinds}; {knives} knife edges (paths < {KNIFE_M:g} m apart); "
            f"median {statistics.median(delays):g} iterations from the nudge to the flip"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
