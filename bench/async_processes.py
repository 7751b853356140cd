"""One slow robot among processes: lockstep against ``--sync async``, in steps per second.

    python bench/async_processes.py                      # 10 robots, robot 9 slowed 3x
    python bench/async_processes.py --robots 4 --period 0.4 --max-iters 30

Launches whole swarms with dias-launch (each robot its own dias-agent process over Zenoh,
on this machine) on a random map, four times: lockstep and async, each with every robot at
``--period`` and with robot ``--slow`` at ``--factor`` times it (lockstep: that robot's
--period; async: ``-p slowed=ROBOT:FACTOR``).  Each robot's rate is its steps over its own
running time, from its log.  Prints per run the median rate of the other robots and the
slowed one's, and the others' rate against their unslowed run: async robots should keep
their pace (the issue asks >= 0.9 x), lockstep robots wait for the slowest every iteration.
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

LINE = re.compile(r"dias-agent (\d+): finished after \d+ iterations in ([\d.]+) s: (\d+) steps")


def run_file(args: argparse.Namespace, sync: str, slowed: bool, out: Path) -> str:
    """The run file of one swarm (docs/runtime.md, "The run file")."""
    lines = [
        f'run = "slow-{sync}-{int(slowed)}"',
        f'out = "{out}"',
        "[scenario]",
        f"random_sources = {args.sources}",
        f"robots = {args.robots}",
        f"map_size = {args.map_size}",
        f"seed = {args.seed}",
        "[algorithm]",
        'policy = "dias"',
        f'sync = "{sync}"',
        f"max_iters = {args.max_iters}",
    ]
    if slowed and sync == "async":
        lines += ["[algorithm.params]", f'slowed = "{args.slow}:{args.factor:g}"']
    lines += ["[swarm]", "start_timeout = 60", f"period = {args.period:g}"]
    if slowed and sync == "lockstep":
        lines += [
            "[[robot]]",
            f"id = {args.slow}",
            f'args = ["--period", "{args.period * args.factor:g}"]',
        ]
    return "\n".join(lines) + "\n"


def rates(logs: Path) -> dict[int, float]:
    """Each robot's steps per second of its own running time, from its log."""
    out = {}
    for log in sorted(logs.glob("agent-*.log")):
        for m in LINE.finditer(log.read_text()):
            out[int(m.group(1))] = int(m.group(3)) / float(m.group(2))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--sources", type=int, default=8)
    ap.add_argument("--map-size", type=float, default=14.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--period", type=float, default=0.5, help="seconds (%(default)s)")
    ap.add_argument("--max-iters", type=int, default=40)
    ap.add_argument("--slow", type=int, default=9, help="the slowed robot (%(default)s)")
    ap.add_argument("--factor", type=float, default=3.0, help="its slow-down (%(default)s)")
    args = ap.parse_args()
    if not 0 <= args.slow < args.robots:
        sys.exit(f"--slow {args.slow}: the swarm has robots 0-{args.robots - 1}")
    table = {}
    with tempfile.TemporaryDirectory() as tmp:
        for sync in ("lockstep", "async"):
            for slowed in (False, True):
                out = Path(tmp) / f"{sync}-{int(slowed)}"
                out.mkdir()
                cfg = out / "run.toml"
                cfg.write_text(run_file(args, sync, slowed, out))
                launch = str(Path(sys.executable).parent / "dias-launch")
                done = subprocess.run([launch, str(cfg)], capture_output=True, text=True)
                if done.returncode != 0:
                    sys.exit(f"{sync}, slowed {slowed}: dias-launch failed: {done.stderr[-2000:]}")
                table[sync, slowed] = rates(out / "logs")
                r = table[sync, slowed]
                print(
                    f"{sync:8} slowed {slowed!s:5}: steps/s {[round(r[i], 2) for i in sorted(r)]}"
                )
    print(f"\n{args.robots} robots, period {args.period:g} s, robot {args.slow} slowed "
          f"{args.factor:g}x, {args.max_iters} iterations at most")  # fmt: skip
    print("| sync | others, unslowed (steps/s) | others, one slowed | others' ratio | "
          "slowed robot |")  # fmt: skip
    print("|---|---|---|---|---|")
    for sync in ("lockstep", "async"):
        base, slow = table[sync, False], table[sync, True]
        others = [i for i in slow if i != args.slow]
        a = statistics.median(base[i] for i in others)
        b = statistics.median(slow[i] for i in others)
        print(f"| {sync} | {a:.2f} | {b:.2f} | x{b / a:.2f} | {slow.get(args.slow, 0):.2f} |")


if __name__ == "__main__":
    main()
