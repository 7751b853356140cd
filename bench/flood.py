"""Memory of agents under a flood by an insider that holds robot 1's certificate.

    python bench/flood.py --seconds 60

Starts a secure field and robots 0 and 2 of paper3 trial 0 (robot 1 is the insider, so
the two wait for it with every subscription declared), then runs tests/attacker.py with
robot 1's certificate for ``--seconds``: forged, far-future, 8 MB and replayed messages as
fast as it can send them.  Prints each agent's resident memory before the flood, its
largest value during it (sampled every 0.5 s) and the growth, in MB, and what the attacker
sent.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from swarm.ports import free_ports

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parent.parent


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for {pid}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0, help="flood duration (default 60)")
    args = p.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="flood-"))
    certs = tmp / "certs"
    subprocess.run([str(BIN / "dias-certs"), str(certs), "--robots", "3"], check=True)
    field_port, a, b = free_ports(3)
    seed = f"tls/127.0.0.1:{field_port}"
    common = ["--run", "flood", "--certs", str(certs), "--set", "paper3", "--trial", "0"]
    procs = [subprocess.Popen([str(BIN / "dias-fieldsim"), *common, "--listen", seed, "--quiet"])]
    agents = {}
    for i, port in ((0, a), (2, b)):
        cmd = [str(BIN / "dias-agent"), "--id", str(i), *common, "--connect", seed]
        cmd += ["--listen", f"tls/127.0.0.1:{port}", "--start-timeout", str(args.seconds + 60)]
        agents[i] = subprocess.Popen(cmd, stderr=subprocess.DEVNULL)
        procs.append(agents[i])
    try:
        time.sleep(4.0)  # joined, waiting for robot 1
        before = {i: rss_mb(p.pid) for i, p in agents.items()}
        peak = dict(before)
        report = tmp / "attacker.json"
        attacker = subprocess.Popen(
            [
                sys.executable,
                str(ROOT / "tests" / "attacker.py"),
                "--run",
                "flood",
                "--connect",
                seed,
                "--certs",
                str(certs),
                "--identity",
                "robot-1",
                "--duration",
                str(args.seconds),
                "--report",
                str(report),
            ]
        )
        while attacker.poll() is None:
            for i, proc in agents.items():
                peak[i] = max(peak[i], rss_mb(proc.pid))
            time.sleep(0.5)
        seen = json.loads(report.read_text())
    finally:
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.wait(10)
    print(
        f"flood of {args.seconds:g} s by robot 1's certificate: {seen['sent']} messages sent, "
        f"{seen['big']} of them 8 MB"
    )
    print("agent  before MB  peak MB  growth MB")
    for i in agents:
        print(f"{i:>5}  {before[i]:9.1f}  {peak[i]:7.1f}  {peak[i] - before[i]:9.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
