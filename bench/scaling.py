"""A robot's cost against the swarm's size, on random maps of constant density.

    python bench/scaling.py                          # 5, 10, 20, 50, 100 robots
    python bench/scaling.py --robots 5,50 --profile  # and where each robot's time goes
    python bench/scaling.py --robots 5,50 --spread   # the robots starting anywhere on the map
    python bench/scaling.py --top-step 0.25          # robots of a top speed, on every map

Each team of n robots searches a random map of ``--area`` m^2 per robot (the side is
sqrt(area n)) with ``--sources`` sources per robot, starting clustered, for ``--iters``
iterations, in process, BLAS pinned to one thread, after one untimed warm-up run, the
sizes' maps interleaved.  Prints, per size, the median over its maps (``--seeds``, and
at least ``--robots-in-all`` robots over them: a small team's cost varies more from map
to map) of the wall time per robot-iteration (the whole in-process swarm's wall time
over n x iterations: a robot's compute, the bus, the codec) and its ratio to the
smallest team's, split into a robot's own compute (the mean ``decision_ms``: its
computing, its waits for the bus left out) and the rest (publishing, filing and
collecting messages, the field's answers, the event loop); each map's figures are the
least of ``--repeats`` runs of it.  ``--plot FILE`` draws the curves.  ``--profile`` runs one
more map per size under cProfile and prints the time per robot-iteration of each part
of an iteration.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import math
import pstats
import statistics
import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits

from agent.settings import Settings
from dias.sim import simulate
from fieldsim.generate import random_scenario
from swarm.cliutil import number

PARTS = {
    "GP fit": "gp.py:fit",
    "GP predict": "gp.py:predict",
    "Voronoi cells": "voronoi.py:cell_labels",
    "neighbours": "voronoi.py:neighbours",
    "EID and I_k": "dias.py:local_coefficients",
    "peaks": "dias.py:potential_source",
    "ergodic control": "ergodic.py:control",
    "seeking MPC": "mpc.py:__call__",
    "gossip rounds": "consensus.py:average_consensus",
    "sample hand-off": "brain.py:hand_off_samples",
    "sources phase": "brain.py:identify_sources",
    "codec: decode + validate": "codec.py:decode",
    "codec: encode": "codec.py:pack_validated",
}
"""What the profile reports: a name, and the function whose cumulative time it is."""


def team_map(n: int, seed: int, area: float, per_robot: float, spread: bool = False):
    """The random map of ``n`` robots: constant area and sources per robot; the team starts
    clustered, or with ``spread`` anywhere on the map (at least 0.5 m apart)."""
    side = math.sqrt(area * n)
    sources = max(1, round(per_robot * n))
    start = max(1.5, 0.6 * math.sqrt(n))  # robots 0.5 m apart must fit in the start disc
    scenario = random_scenario(sources, seed, n, map_size=side, start_cluster=start)
    if not spread:
        return scenario
    rng = np.random.default_rng([seed, n])
    starts: list[np.ndarray] = []
    while len(starts) < n:
        p = rng.uniform(0.0, side, 2)
        if all(np.hypot(*(p - q)) >= 0.5 for q in starts):
            starts.append(p)
    return dataclasses.replace(
        scenario, robot_starts=tuple((float(x), float(y)) for x, y in starts)
    )


def settings(args: argparse.Namespace) -> Settings:
    """The robots' settings: the defaults, with ``--top-step`` if given."""
    return Settings(top_step=args.top_step)


def per_robot_iteration(n: int, seed: int, args: argparse.Namespace) -> tuple[float, float]:
    """Wall seconds per robot-iteration of one run, and its robots' mean own compute per
    iteration (``decision_ms``: all but their waits for peers and the field), each the
    least of ``args.repeats`` runs of it: the run is deterministic, so what
    differs between its repeats is the machine's noise (a shared host's other tenants),
    which only ever adds time."""
    scenario = team_map(n, seed, args.area, args.sources, args.spread)
    walls, decisions = [], []
    for _ in range(args.repeats):
        started = time.perf_counter()
        result = simulate(
            scenario, policy=args.policy, settings=settings(args), max_iters=args.iters, seed=seed
        )
        walls.append((time.perf_counter() - started) / (n * result["iterations"]))
        own = [ms for robot in result["timing"]["decision_ms"] for ms in robot]
        decisions.append(statistics.fmean(own) / 1e3)
    return min(walls), min(decisions)


def profile(n: int, args: argparse.Namespace) -> dict[str, float]:
    """Milliseconds per robot-iteration of each of :data:`PARTS`, one map under cProfile."""
    scenario = team_map(n, 1000, args.area, args.sources, args.spread)
    prof = cProfile.Profile()
    prof.enable()
    result = simulate(
        scenario, policy=args.policy, settings=settings(args), max_iters=args.iters, seed=1000
    )
    prof.disable()
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    per = 1e3 / (n * result["iterations"])
    out = {}
    for part, where in PARTS.items():
        file, func = where.split(":")
        cum = sum(v[3] for (f, _, name), v in stats.items() if f.endswith(file) and name == func)
        out[part] = cum * per
    out["total"] = sum(v[2] for v in stats.values()) * per
    return out


def positive(text: str) -> int:
    """An argument that must be a whole number of at least 1."""
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, not {text!r}")
    return int(text)


def sizes_of(text: str) -> list[int]:
    """``--robots``: team sizes, whole numbers of at least 1, comma separated."""
    return [positive(item.strip()) for item in text.split(",")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument(
        "--robots", type=sizes_of, default="5,10,20,50,100", help="team sizes (default %(default)s)"
    )
    ap.add_argument("--iters", type=positive, default=20, help="iterations per run (%(default)s)")
    ap.add_argument(
        "--seeds", type=positive, default=3, help="maps per size, at least (%(default)s)"
    )
    ap.add_argument(
        "--robots-in-all",
        type=positive,
        default=100,
        help="robots over a size's maps (%(default)s)",
    )
    ap.add_argument(
        "--repeats",
        type=positive,
        default=2,
        help="runs of each map, the least taken (%(default)s)",
    )
    ap.add_argument(
        "--area", type=number(0.0, above=True), default=18.0, help="m^2 per robot (%(default)s)"
    )
    ap.add_argument(
        "--sources",
        type=number(0.0, above=True),
        default=0.6,
        help="sources per robot (%(default)s)",
    )
    ap.add_argument("--policy", default="dias")
    ap.add_argument(
        "--spread", action="store_true", help="start the robots anywhere on the map, not clustered"
    )
    ap.add_argument(
        "--top-step",
        type=number(0.0, above=True),
        metavar="M",
        help="a robot's longest step an iteration, metres (default: the authors' uncapped model)",
    )
    ap.add_argument("--profile", action="store_true", help="also where the time goes")
    ap.add_argument("--plot", metavar="FILE", help="draw the curve to FILE (PNG)")
    args = ap.parse_args()
    sizes = args.robots
    medians: dict[int, float] = {}
    with threadpool_limits(limits=1):
        print(
            f"{args.policy}, {args.iters} iterations, {args.area:g} m^2 and "
            f"{args.sources:g} sources per robot, median over at least "
            f"{args.seeds} maps and {args.robots_in_all} robots a size, "
            f"the least of {args.repeats} runs of each"
            + (", robots starting spread over the map" if args.spread else "")
            + (f", steps of at most {args.top_step:g} m" if args.top_step else "")
        )
        per_robot_iteration(sizes[0], 10_000, args)  # warm-up: imports, caches, allocator
        maps = {n: max(args.seeds, math.ceil(args.robots_in_all / n)) for n in sizes}
        # Interleaved, each size's maps spread evenly over the whole run, so that a drift
        # of the machine's speed (clock, other load) weighs on every size alike.
        order = sorted(((seed + 0.5) / maps[n], n, seed) for n in sizes for seed in range(maps[n]))
        times = {}
        for k, (_, n, seed) in enumerate(order, 1):
            times[n, seed] = per_robot_iteration(n, seed, args)
            print(f"\r{k}/{len(order)} runs", end="", file=sys.stderr, flush=True)
        print(file=sys.stderr)
        own: dict[int, float] = {}  # a robot's own compute, the median over the maps
        for n in sizes:
            runs = [times[n, seed][0] for seed in range(maps[n])]
            medians[n] = statistics.median(runs)
            own[n] = statistics.median(times[n, seed][1] for seed in range(maps[n]))
            rest = {k: medians[k] - own[k] for k in (n, sizes[0])}
            side = math.sqrt(args.area * n)
            print(
                f"{n:4d} robots, {side:5.1f} m map: {1e3 * medians[n]:6.1f} ms per "
                f"robot-iteration (x{medians[n] / medians[sizes[0]]:.2f} of {sizes[0]} "
                f"robots; {len(runs)} maps: "
                + ", ".join(f"{1e3 * r:.1f}" for r in runs)
                + f"); a robot's own compute {1e3 * own[n]:.1f} ms "
                f"(x{own[n] / own[sizes[0]]:.2f}), the rest {1e3 * rest[n]:.1f} ms "
                f"(x{rest[n] / rest[sizes[0]]:.2f})",
                flush=True,
            )
        if args.profile:
            table = {n: profile(n, args) for n in sizes}
            print("\nms per robot-iteration under cProfile (its overhead inflates all)")
            print(f"{'part':26s}" + "".join(f"{n:>9d}" for n in sizes))
            for part in [*PARTS, "total"]:
                print(f"{part:26s}" + "".join(f"{table[n][part]:9.2f}" for n in sizes))
    if args.plot:
        plot(medians, own, args)


def plot(medians: dict[int, float], own: dict[int, float], args: argparse.Namespace) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted(medians)
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(sizes, [1e3 * medians[n] for n in sizes], "o-", label="wall")
    ax.plot(sizes, [1e3 * own[n] for n in sizes], "s--", label="a robot's own compute")
    ax.legend(fontsize=8)
    ax.set_xscale("log")
    ax.set_xticks(sizes, [str(n) for n in sizes])
    ax.set_ylim(bottom=0)
    ax.set_xlabel(f"robots (map side sqrt({args.area:g} n) m)")
    ax.set_ylabel("ms per robot-iteration")
    speed = f", steps of at most {args.top_step:g} m" if args.top_step else ""
    ax.set_title(f"{args.policy}, in process, one BLAS thread{speed}", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.plot, dpi=120)
    print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
