"""How long a TCP connect-and-close burst keeps a legitimate TLS session from the field.

    python bench/tls_flood.py                 # 5 s bursts from 4 threads, both modes
    python bench/tls_flood.py --seconds 1 --wait 60

For each mode, a secure server listens on loopback, 4 threads connect to its TLS port
and close at once for ``--seconds``, then a supervisor session (certificates of the same
run) asks ``field/info`` until it is answered, for ``--wait`` seconds at most:

* ``zenoh``: a bare Zenoh peer with the field's certificate listening on the port itself
  (Zenoh's TLS listener sleeps 100 ms after each failed handshake);
* ``gated``: ``dias-fieldsim``, whose gate (swarm/net/gate.py) owns the port.

It prints, per mode, the connections made and the seconds from the burst's end to the
first answer ("none" if there was none within ``--wait``).
"""

from __future__ import annotations

import argparse
import contextlib
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import zenoh

from swarm.net.zsession import make_config
from swarm.ports import free_port

RUN = "flood"
BIN = Path(sys.executable).parent


def _zenoh_server(certs: Path, port: int) -> tuple[zenoh.Session, object]:
    cfg = make_config([f"tls/127.0.0.1:{port}"], [], certs=certs, identity="field", run=RUN)
    session = zenoh.open(cfg)
    info = session.declare_queryable(f"dias/{RUN}/field/info", lambda q: q.reply(q.key_expr, b"{}"))
    return session, info


def _burst(port: int, seconds: float) -> int:
    count = [0]
    end = time.monotonic() + seconds

    def hammer() -> None:
        while time.monotonic() < end:
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 1):
                count[0] += 1

    threads = [threading.Thread(target=hammer) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return count[0]


def _first_answer(certs: Path, port: int, wait: float) -> float | None:
    cfg = make_config([], [f"tls/127.0.0.1:{port}"], certs=certs, identity="supervisor", run=RUN)
    began = time.monotonic()
    session = zenoh.open(cfg)
    try:
        while time.monotonic() - began < wait:
            replies = list(session.get(f"dias/{RUN}/field/info", timeout=2.0))
            if any(r.ok is not None for r in replies):
                return time.monotonic() - began
            time.sleep(0.2)
        return None
    finally:
        session.close()


def measure(mode: str, certs: Path, seconds: float, wait: float) -> tuple[int, float | None]:
    port = free_port()
    field = None
    if mode == "zenoh":
        session, _ = _zenoh_server(certs, port)
    else:
        cmd = [str(BIN / "dias-fieldsim"), "--run", RUN, "--set", "paper3", "--trial", "0"]
        cmd += ["--certs", str(certs), "--listen", f"tls/127.0.0.1:{port}", "--quiet"]
        field = subprocess.Popen(cmd)
    try:
        time.sleep(2.0)  # listening
        made = _burst(port, seconds)
        return made, _first_answer(certs, port, wait)
    finally:
        if field is not None:
            field.terminate()
            field.wait(10)
        else:
            session.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="burst length (default 5)")
    ap.add_argument("--wait", type=float, default=90.0, help="longest wait for an answer")
    ap.add_argument("--modes", default="zenoh,gated")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        certs = Path(tmp) / "certs"
        subprocess.run([str(BIN / "dias-certs"), str(certs), "--robots", "1"], check=True)
        for mode in args.modes.split(","):
            made, answered = measure(mode, certs, args.seconds, args.wait)
            after = "none" if answered is None else f"{answered:.1f} s"
            print(f"{mode}: {made} connections in {args.seconds:g} s; first answer: {after}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
