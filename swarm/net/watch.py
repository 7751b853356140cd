"""Watching a running swarm from outside, to act at a chosen iteration (kill a robot at
iteration 10, say): the tests and bench/rejoin.py do this to a local.sh run."""

from __future__ import annotations

import contextlib
import threading

import zenoh

from swarm.net.zsession import make_config
from swarm.wire.codec import decode


def wait_for_iteration(endpoint: str, key: str, t: int, timeout: float) -> bool:
    """Whether a message on ``key`` (a key expression) of iteration ``t`` or later arrives
    within ``timeout`` seconds, through a session connected to ``endpoint`` (an insecure
    run: in a secure one only its identities may subscribe)."""
    reached = threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:
        with contextlib.suppress(Exception):  # anything undecodable is not the iteration
            if decode(sample.payload.to_bytes()).t >= t:
                reached.set()

    session = zenoh.open(make_config(connect=[endpoint]))
    try:
        session.declare_subscriber(key, on_sample)
        return reached.wait(timeout)
    finally:
        session.close()
