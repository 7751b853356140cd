"""Iteration rate and runtime overhead of the Zenoh swarm, one process per robot.

    python bench/zenoh_rate.py --set paper3 --trials 0-2
    python bench/zenoh_rate.py --random-sources 10 --robots 10 --seed 1
    python bench/zenoh_rate.py --set paper3 --trials 0-4 --viewer

With ``--viewer`` each trial runs twice, alternately without and with a live viewer
(``local.sh --view`` and a WebSocket client subscribed to every channel, reading all it
is sent), and the table gives the ratio of the rates, pair by pair and as a median.

Each trial runs through ``deploy/local.sh`` (field, recorder and one agent
process per robot on loopback) and is measured from its recording alone:

* **iterations/s**: iterations divided by the time from the first to the last
  ``estimate`` message the recorder received;
* **overhead per iteration**: the wall time of an iteration (between the last
  ``estimate`` of iteration t-1 and the last of t, as received) minus the
  slowest robot's own decision time in it, i.e. what the runtime adds to the
  critical path: messaging, lockstep waits, field queries, encoding.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from dias.mcaplog import read_mcap
from swarm.ports import free_port
from swarm.wire.codec import decode

ROOT = Path(__file__).resolve().parent.parent


def measure(recording: Path) -> dict:
    last_seen: dict[int, int] = defaultdict(int)  # t -> latest receive time (ns)
    slowest: dict[int, float] = defaultdict(float)  # t -> max decision ms
    for topic, data, log_ns, encoding in read_mcap(recording):
        if encoding != "msgpack" or not topic.endswith("/estimate"):
            continue
        msg = decode(data)
        last_seen[msg.t] = max(last_seen[msg.t], log_ns)
        slowest[msg.t] = max(slowest[msg.t], float(msg.body["decision_ms"]))
    ts = sorted(last_seen)
    wall_ms = np.array([(last_seen[t] - last_seen[t - 1]) / 1e6 for t in ts[1:]])
    compute_ms = np.array([slowest[t] for t in ts[1:]])
    span = (last_seen[ts[-1]] - last_seen[ts[0]]) / 1e9
    return {
        "iterations": len(ts),
        "rate": (len(ts) - 1) / span if span > 0 else float("nan"),
        "wall_ms": float(np.median(wall_ms)),
        "compute_ms": float(np.median(compute_ms)),
        "overhead_ms": float(np.median(wall_ms - compute_ms)),
        "overhead_p90_ms": float(np.percentile(wall_ms - compute_ms, 90)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--set", default="paper3")
    ap.add_argument("--trials", default="0-2", help="range like 0-2 (with --set)")
    ap.add_argument("--random-sources", type=int)
    ap.add_argument("--robots", type=int)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--viewer", action="store_true", help="each trial without and with a live viewer"
    )
    ap.add_argument("extra", nargs="*", help="more deploy/local.sh options, after --")
    a = ap.parse_args()
    if a.random_sources:
        runs = [["--random-sources", str(a.random_sources), "--seed", str(a.seed)]]
    else:
        lo, _, hi = a.trials.partition("-")
        runs = [
            ["--set", a.set, "--trial", str(t), "--seed", str(a.seed)]
            for t in range(int(lo), int(hi or lo) + 1)
        ]
    rows = []
    for args in runs:
        if a.robots:
            args += ["--robots", str(a.robots)]
        m, line = run_local([*args, *a.extra])
        rows.append(m)
        if a.viewer:
            v, _ = run_local([*args, *a.extra], viewer=True)
            m["viewer_rate"], m["viewer_messages"] = v["rate"], v["viewer_messages"]
            line += (
                f"; with a viewer {v['rate']:.1f} it/s ({v['viewer_messages']} messages "
                f"received), ratio {v['rate'] / m['rate']:.3f}"
            )
        print(f"{' '.join(args)}: {line}", flush=True)
    if len(rows) > 1:
        print(
            f"median over {len(rows)} runs: {np.median([r['rate'] for r in rows]):.1f} it/s, "
            f"overhead {np.median([r['overhead_ms'] for r in rows]):.1f} ms per iteration"
        )
    if a.viewer:
        ratios = [r["viewer_rate"] / r["rate"] for r in rows]
        print(
            f"with a viewer: median {np.median([r['viewer_rate'] for r in rows]):.2f} it/s "
            f"against {np.median([r['rate'] for r in rows]):.2f}; ratio per pair "
            f"{', '.join(f'{x:.3f}' for x in ratios)}, median {np.median(ratios):.3f}"
        )


def run_local(args: list[str], viewer: bool = False) -> tuple[dict, str]:
    """One local.sh run, measured from its recording (with a viewer watching it live)."""
    with tempfile.TemporaryDirectory() as out:
        cmd = ["bash", str(ROOT / "deploy" / "local.sh"), *args, "--out", out, "--quiet"]
        received = [0]
        watcher = None
        if viewer:
            port = free_port()
            cmd += ["--view", str(port)]
            watcher = threading.Thread(target=_drain, args=(port, received), daemon=True)
            watcher.start()
        proc = subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            env={**os.environ, "DIAS_BIN": str(Path(sys.executable).parent)},
        )
        if proc.returncode != 0:
            sys.exit(f"local.sh failed: {proc.stderr.strip().splitlines()[-1:]}")
        if watcher is not None:
            watcher.join(10)
        m = measure(Path(out) / "run.mcap")
    m["viewer_messages"] = received[0]
    line = (
        f"{m['iterations']} iterations at {m['rate']:.1f} it/s; "
        f"per iteration: wall {m['wall_ms']:.1f} ms, slowest robot's compute "
        f"{m['compute_ms']:.1f} ms, runtime overhead {m['overhead_ms']:.1f} ms "
        f"(p90 {m['overhead_p90_ms']:.1f}) [medians]; {proc.stdout.strip()}"
    )
    return m, line


def _drain(port: int, received: list[int]) -> None:
    """A viewer: subscribe to every channel the server advertises, read until it closes."""
    from websockets.exceptions import ConnectionClosed, InvalidHandshake
    from websockets.sync.client import connect

    deadline = time.monotonic() + 60
    while True:
        try:
            ws = connect(f"ws://127.0.0.1:{port}/", subprotocols=["foxglove.sdk.v1"])
            break
        except (OSError, InvalidHandshake):  # not listening, or not answering, yet
            if time.monotonic() > deadline:
                return
            time.sleep(0.1)
    with ws:
        try:
            for frame in ws:
                if isinstance(frame, bytes):
                    received[0] += 1
                    continue
                op = json.loads(frame)
                if op["op"] == "advertise":
                    subs = [{"id": c["id"], "channelId": c["id"]} for c in op["channels"]]
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        except ConnectionClosed:
            pass


if __name__ == "__main__":
    main()
