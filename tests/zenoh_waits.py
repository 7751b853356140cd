"""Waiting on a live run from a test's own Zenoh session: a robot's token, the field's
answers."""

from __future__ import annotations

import json
import time

import zenoh

from swarm.net.zsession import make_config


def wait_for_token(seed: str, run: str, who: int | str, seconds: float = 30) -> None:
    """Until ``who`` (a robot id or "field") holds its liveliness token in ``run``."""
    session = zenoh.open(make_config(connect=[seed]))
    try:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if any(r.ok is not None for r in session.liveliness().get(f"dias/{run}/alive/{who}")):
                return
            time.sleep(0.1)
        raise AssertionError(f"{who} of run {run} never held its token")
    finally:
        session.close()


def wait_for_requests(seed: str, run: str, n: int, seconds: float = 60) -> None:
    """Until the field has answered ``n`` requests (asked through its JSON info queryable)."""
    session = zenoh.open(make_config(connect=[seed]))
    try:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            for reply in session.get(f"dias/{run}/field/info", timeout=1.0):
                if (
                    reply.ok is not None
                    and json.loads(reply.ok.payload.to_bytes())["requests"] >= n
                ):
                    return
            time.sleep(0.1)
        raise AssertionError(f"the field of run {run} did not reach {n} requests")
    finally:
        session.close()
