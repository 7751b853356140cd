"""DIAS driving simulated ROS 2 robots (deploy/local.sh --body ros2) against dias-sim, trial
by trial, and what the ros2 body adds to an iteration.

    python bench/ros2_robots.py --trials 0-2                        # holonomic, no lag
    python bench/ros2_robots.py --trials 0-9 --drive unicycle \\
        --robot-args "--max-speed 0.2 --max-accel 0.5 --max-turn 2 --sensor-lag 2"

For each trial: iterations and sources found by both, the largest gap between their
paths, and the ros2 body's command-to-pose latency (the time from publishing a step's
command to receiving the pose it led to, over Zenoh on loopback) as median and 95th
percentile over every robot-iteration.  Runs one trial at a time, with mutual TLS.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from dias.sim import simulate
from fieldsim import paper_trial

LOCAL_SH = Path(__file__).resolve().parents[1] / "deploy" / "local.sh"


def trials(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--set", default="paper3")
    p.add_argument("--trials", type=trials, default=trials("0-2"), metavar="A-B")
    p.add_argument("--drive", choices=("holonomic", "unicycle"), default="holonomic")
    p.add_argument("--robot-args", default="", help="extra dias-ros2-robot arguments")
    args = p.parse_args()
    bin_dir = Path(sys.executable).parent
    env = {"DIAS_BIN": str(bin_dir), "PATH": f"{bin_dir}:/usr/bin:/bin"}
    print(f"{args.set}, {args.drive} ROS 2 robots {args.robot_args or '(no limits, no lag)'}")
    print("trial | dias-sim: iterations, found | ros2: iterations, found | path gap (m)")
    latencies: list[tuple[float, float]] = []
    rows = []
    for k in args.trials:
        sim = simulate(paper_trial(args.set, k))
        with tempfile.TemporaryDirectory() as out:
            cmd = ["bash", str(LOCAL_SH), "--set", args.set, "--trial", str(k), "--body", "ros2",
                   "--ros-drive", args.drive, "--out", out, "--quiet", "--no-figure"]  # fmt: skip
            if args.robot_args:
                cmd += ["--ros-robot", args.robot_args]
            proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600)
            if proc.returncode != 0:
                print(f"trial {k}: local.sh failed: {proc.stderr.strip()[-300:]}")
                continue
            ros = json.loads((Path(out) / "result.json").read_text())
            for log in Path(out, "logs").glob("agent-*.log"):
                m = re.search(
                    r"command to pose ([\d.]+) ms median, ([\d.]+) ms p95", log.read_text()
                )
                if m:  # each robot's median and 95th percentile (the body's summary)
                    latencies.append((float(m.group(1)), float(m.group(2))))
        gap = max(
            math.dist(a, b)
            for pa, pb in zip(ros["trajectories"], sim["trajectories"], strict=True)
            for a, b in zip(pa, pb, strict=False)
        )
        found = (sum(s["found_at"] is not None for s in sim["sources"]),
                 sum(s["found_at"] is not None for s in ros["sources"]))  # fmt: skip
        rows.append((sim["iterations"], ros["iterations"], found))
        n = len(sim["sources"])
        print(f"{k:5d} | {sim['iterations']:4d}, {found[0]}/{n} | {ros['iterations']:4d}, "
              f"{found[1]}/{n} | {gap:.2e}", flush=True)  # fmt: skip
    if rows:
        ratio = statistics.median(r[1] / r[0] for r in rows)
        print(f"median iterations ratio ros2/dias-sim: {ratio:.2f}; all found: "
              f"dias-sim {sum(r[2][0] == n for r in rows)}/{len(rows)}, "
              f"ros2 {sum(r[2][1] == n for r in rows)}/{len(rows)}")  # fmt: skip
    if latencies:
        med = statistics.median(m for m, _ in latencies)
        p95 = statistics.median(q for _, q in latencies)
        top = max(q for _, q in latencies)
        print(f"command to pose over {len(latencies)} robot runs: median of medians {med:.2f} "
              f"ms, median of 95th percentiles {p95:.2f} ms, largest {top:.2f} ms")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
