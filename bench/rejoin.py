"""What a restarted robot buys the swarm: robot 1 SIGKILLed at iteration 10 of a
``deploy/local.sh`` run, then left dead, or started again with ``--rejoin``.

    python bench/rejoin.py --set paper3 --trials 0-2 --period 0.2

For each trial it runs three conditions through local.sh (one process per robot on
loopback, robots paced at ``--period`` seconds an iteration, so that a restarted
process, which takes 1-2 s to start, comes back while the run is still going):

* **unbroken**: nobody is killed;
* **killed**: robot 1 is SIGKILLed once the recording shows its estimate of iteration 10;
* **rejoined**: the same, and ``--restart-after`` seconds later robot 1's own command
  line runs again with ``--rejoin``.

It prints, per trial and condition, the iterations to find every source, whether all
were found, the iteration the robot rejoined at, and the deadlines any robot hit.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from swarm.net.watch import wait_for_iteration
from swarm.ports import free_port

ROOT = Path(__file__).resolve().parent.parent
KILLED = 1


def run(scenario: list[str], condition: str, args: argparse.Namespace, out: Path) -> dict:
    port, name = free_port(), f"rejoin-bench-{os.getpid()}-{out.name}"
    cmd = ["bash", str(ROOT / "deploy" / "local.sh"), *scenario, "--run", name, "--insecure"]
    cmd += ["--port", str(port), "--period", str(args.period), "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    robot = None
    if condition != "unbroken":
        key = f"dias/{name}/robot/{KILLED}/estimate"
        if not wait_for_iteration(f"tcp/127.0.0.1:{port}", key, args.kill_at, 120):
            proc.kill()
            raise SystemExit(f"{condition}: the run never reached iteration {args.kill_at}")
        pattern = f"dias-agent --id {KILLED} --run {name}"
        pid = int(subprocess.check_output(["pgrep", "-f", pattern]))
        argv = [a.decode() for a in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0") if a]
        os.kill(pid, signal.SIGKILL)
        if condition == "rejoined":
            time.sleep(args.restart_after)
            log = (out / "logs" / "agent-1-rejoined.log").open("w")
            robot = subprocess.Popen([*argv, "--rejoin"], stderr=log)
    proc.communicate(timeout=600)
    if robot is not None:
        robot.wait(timeout=60)
    result = json.loads((out / "result.json").read_text())
    rejoined = result["robots_rejoined"]
    return {
        "iterations": result["iterations"],
        "all_found": result["all_found"],
        "rejoined_at": rejoined[0]["at"] if rejoined else None,
        "timeouts": sum(c["timeouts"] for c in result["traffic"].values()),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--set", default="paper3")
    p.add_argument("--trials", default="0-2", help="a range, e.g. 0-2")
    p.add_argument("--period", type=float, default=0.2, help="seconds per iteration")
    p.add_argument("--kill-at", type=int, default=10)
    p.add_argument("--restart-after", type=float, default=1.0, help="seconds")
    args = p.parse_args()
    lo, _, hi = args.trials.partition("-")
    if not (lo.isdigit() and (hi.isdigit() or not hi)):
        p.error(f"--trials: expected K or A-B, got {args.trials!r}")
    if not (math.isfinite(args.period) and 0 <= args.period <= 3600):
        p.error(f"--period: expected 0 to 3600 seconds, got {args.period}")
    if args.kill_at < 1 or not (math.isfinite(args.restart_after) and args.restart_after >= 0):
        p.error("--kill-at must be >= 1 and --restart-after a finite number >= 0")
    print("| trial | condition | iterations | all found | rejoined at | deadlines hit |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for trial in range(int(lo), int(hi or lo) + 1):
            for condition in ("unbroken", "killed", "rejoined"):
                out = Path(tmp) / f"t{trial}-{condition}"
                r = run(["--set", args.set, "--trial", str(trial)], condition, args, out)
                at = "-" if r["rejoined_at"] is None else r["rejoined_at"]
                print(
                    f"| {trial} | {condition} | {r['iterations']} | "
                    f"{'yes' if r['all_found'] else 'no'} | {at} | {r['timeouts']} |",
                    flush=True,
                )


if __name__ == "__main__":
    sys.exit(main())
