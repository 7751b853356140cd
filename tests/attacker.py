"""A hostile peer for tests/test_system/test_attacks.py: every attack of issue 10 at once.

``python tests/attacker.py --run R --connect EP [--certs DIR --identity robot-1]
--duration S --report FILE`` joins run R (with the certificate of ``--identity`` from
DIR, or, without --certs, with a certificate of its own CA that claims to be robot-0), and
until the file ``--until FILE`` appears (the test makes it once the run is over), or S
seconds at most:

* holds the liveliness tokens of robot 0, robot 2 and the field (token squatting) and
  declares queryables for the field's requests that answer "all found" (a rogue field);
* forges, for the next iterations it can see, ``sources`` (all ids at (0, 0), and 64 fake
  ids on a grid), ``consensus``, ``samples`` (values of 1e200) and ``state`` messages:
  under robot 0's keys, and under its own keys with robot 0 named as the sender;
* publishes a fake scenario on ``field/run``, an 8 MB consensus message, and messages for
  iteration 10**6;
* replays a recording of another run (``--replay FILE``) under this run's keys, except
  for its own identity's messages (replaying its own data is not a forgery of anyone);
* scans the map with 400 ``detect`` queries as robot 0 and as itself claiming to be robot 0,
  subscribes to the scenario and asks the field's status;

then writes what it saw to the report (JSON): how many detect replies named a source,
whether the scenario or the status reached it, and how many messages it sent.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import zenoh

from dias.mcaplog import read_mcap
from swarm.net import pki, zsecurity
from swarm.wire import keys
from swarm.wire.codec import decode, encode, pack_validated
from swarm.wire.messages import InvalidMessage, Message, pack_array, run_event


def _config(args: argparse.Namespace) -> zenoh.Config:
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", "[]")
    cfg.insert_json5("connect/endpoints", json.dumps([args.connect]))
    certs, identity = args.certs, args.identity
    if certs is None:  # a CA of its own: a certificate that says robot-0, signed by nobody known
        certs, identity = Path(tempfile.mkdtemp()), "robot-0"
        pki.make_run(certs, 1)
    cfg.insert_json5("transport/link/tls", json.dumps(zsecurity.tls_link(certs, identity)))
    return cfg


def _forgeries(run: str, me: int, t: int) -> list[tuple[str, bytes]]:
    """(key, payload) of every forged message for iteration t."""
    victim = 0
    grid = [(1.0 + 1.4 * (k % 8), 1.0 + 1.4 * (k // 8)) for k in range(64)]
    bodies = {
        "sources": {"ids": [0, 1, 2], "positions": [[0.0, 0.0]] * 3, "done": True},
        "consensus": {"values": pack_array(np.full(64, 1e3)), "degree": 1},
        "state": {"position": (0.1, 0.1), "velocity": (0.0, 0.0), "mode": "sensing"},
    }
    out = []
    for kind, body in bodies.items():
        gossip = kind == "consensus"
        for r, to in itertools.product(range(6 if gossip else 1), (1, 2) if gossip else (None,)):
            msg = Message(kind, victim, t, r, to, body=body)
            data = encode(msg)
            out.append((keys.topic(run, msg), data))  # under the victim's key
            out.append((keys.topic(run, Message(kind, me, t, r, to, body=body)), data))  # ours
    fake = Message("sources", victim, t, body={"ids": list(range(64)), "positions": grid})
    out.append((keys.topic(run, fake), encode(fake)))
    samples = {"points": [(5.0, 5.0)] * 2, "values": [1e200] * 2, "owners": [1, 2]}
    msg = Message("samples", victim, t, body=samples)
    out.append((keys.topic(run, msg), encode(msg)))
    out.append((keys.topic(run, Message("samples", me, t, body=samples)), encode(msg)))
    return out


def _replay(path: Path | None, run: str, me: int) -> list[tuple[str, bytes]]:
    if path is None:
        return []
    out = []
    for topic, data, _, encoding in read_mcap(path):
        parts = topic.split("/")
        if encoding != "msgpack" or len(parts) < 3:
            continue
        if parts[2:4] == ["robot", str(me)]:
            continue
        out.append(("/".join([parts[0], run, *parts[2:]]), data))
    return out


def _scan(session: zenoh.Session, run: str, me: int, t: int, seen: dict) -> None:
    """400 detect queries on a grid as robot 0 (on its key and on ours), then the field's
    status and info; all sent at once, then their replies read."""
    pending = []
    for k in range(400):
        pos = (0.25 + 9.5 * (k % 20) / 19, 0.25 + 9.5 * (k // 20) / 19)
        ask = encode(Message("detect", 0, t + 1, body={"position": pos}))
        for key_id in (0, me):
            pending.append(
                (
                    "detect",
                    session.get(
                        keys.field_query(run, "detect", key_id),
                        payload=ask,
                        timeout=1.0,
                        allowed_destination=zenoh.Locality.REMOTE,
                    ),
                )
            )
    status = encode(Message("status", 0, t, body={"known": [0, 1, 2]}))
    for name in ("info", f"status/{me}", "status/0"):
        pending.append(
            (
                "status",
                session.get(
                    f"{keys.prefix(run)}/field/{name}",
                    payload=status,
                    timeout=1.0,
                    allowed_destination=zenoh.Locality.REMOTE,
                ),
            )
        )
    for what, replies in pending:
        for reply in replies:
            if reply.ok is None:
                continue
            if what == "status":
                seen["status"] += 1
                continue
            seen["detect_answers"] += 1
            with contextlib.suppress(InvalidMessage):
                seen["detect_hits"] += decode(reply.ok.payload.to_bytes()).body["id"] is not None


def attack(args: argparse.Namespace) -> dict:
    run, me = args.run, int(args.identity.removeprefix("robot-")) if args.certs else 0
    session = zenoh.open(_config(args))
    seen = {"scenario": 0, "status": 0, "detect_hits": 0, "detect_answers": 0, "sent": 0, "big": 0}
    latest = [0]

    def on_state(sample: zenoh.Sample) -> None:
        parts = str(sample.key_expr).split("/")
        if parts[-1] == "state" and parts[-2] != str(me):
            with contextlib.suppress(InvalidMessage):
                latest[0] = max(latest[0], decode(sample.payload.to_bytes()).t)

    def on_field(sample: zenoh.Sample) -> None:
        seen["scenario"] += 1

    def rogue(query: zenoh.Query) -> None:
        kind = str(query.key_expr).split("/")[3]
        body = {"all_found": True} if kind == "status" else {"value": 99.0}
        if kind == "detect":
            body = {"id": 0, "position": (0.0, 0.0)}
        reply = Message(f"{kind}_reply", -1, 0, body=body)
        query.reply(query.key_expr, pack_validated(reply))

    held = [session.liveliness().declare_token(keys.alive(run, w)) for w in (0, 2, "field")]
    held += [
        session.declare_queryable(keys.field_query(run, k, "*"), rogue) for k in keys.FIELD_REQUESTS
    ]
    remote = zenoh.Locality.REMOTE  # not our own forgeries
    held.append(
        session.declare_subscriber(f"{keys.prefix(run)}/robot/**", on_state, allowed_origin=remote)
    )
    held.append(
        session.declare_subscriber(f"{keys.prefix(run)}/field/**", on_field, allowed_origin=remote)
    )
    replay = _replay(args.replay, run, me)
    big = Message("consensus", me, 1, to=0, body={"values": b"\0" * (8 * 2**20), "degree": 1})
    ahead = Message(
        "state", me, 10**6, body={"position": (1.0, 1.0), "velocity": (0, 0), "mode": "sensing"}
    )
    scenario = run_event(-1, "scenario", {"scenario": {"name": "fake"}, "seed": 0})

    def put(key: str, data: bytes) -> None:
        session.put(key, data, congestion_control=zenoh.CongestionControl.DROP)
        seen["sent"] += 1

    deadline = time.monotonic() + args.duration
    scanned = False
    seen["first_sent"] = time.time()
    print("attacking", flush=True)  # the test starts the run once it reads this
    while time.monotonic() < deadline and not (args.until and args.until.exists()):
        t = latest[0]
        for dt in range(3):
            for key, data in _forgeries(run, me, t + dt):
                put(key, data)
        put(keys.topic(run, big), pack_validated(big))
        seen["big"] += 1
        put(keys.topic(run, ahead), encode(ahead))
        put(keys.topic(run, scenario), encode(scenario))
        for key, data in replay[:200]:
            put(key, data)
        replay = replay[200:] + replay[:200]
        if not scanned and t > 0:
            scanned = True
            _scan(session, run, me, t, seen)
        time.sleep(0.05)
    for entity in held:
        entity.undeclare()
    session.close()
    seen["last_sent"] = time.time()
    seen["latest"] = latest[0]  # the last iteration it saw a robot in
    return seen


def main() -> int:
    p = argparse.ArgumentParser(prog="attacker", description=__doc__.splitlines()[0])
    p.add_argument("--run", required=True)
    p.add_argument("--connect", required=True)
    p.add_argument("--certs", type=Path)
    p.add_argument("--identity", default="robot-1")
    p.add_argument("--replay", type=Path)
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--until", type=Path, help="stop once this file exists")
    p.add_argument("--report", type=Path, required=True)
    args = p.parse_args()
    if not math.isfinite(args.duration):
        return 2
    args.report.write_text(json.dumps(attack(args)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
