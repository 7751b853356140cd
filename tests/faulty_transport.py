"""A robot gone bad, for tests/test_system/test_attacks.py: the Zenoh transport, with a
fault that changes what its own robot sends in its own name (the access rules let it
send nothing else), as a broken sensor, a bug or a hostile holder of its key would.

    dias-agent --id 1 --transport faulty_transport --fault NAME --fault-report FILE ...

(with ``tests`` on ``PYTHONPATH``; ``deploy/local.sh --robot 1 "..."`` passes it to robot
1 alone).  The faults are the hostile tester's of issue 20:

=================  ====================================================================
``detect-scan``    besides each real ``detect``, 24 at claimed iterations 1000, 2000, ...
                   across the map; what they find is declared
``fake-sources``   declares ids 0, 1, 2 at (0.5, 0.5) and 64 made-up ids
``gossip-extreme`` every gossip value +-1.7e308, alternating by round
``sample-extreme`` every sample handed over is 1e300
``sample-flood``   15 000 samples for each peer in every samples message of its first 20
                   iterations
``stall``          holds its token and publishes nothing
``slow-walk``      waits 2.2 s before each message
``key-flood``      100 000 one-byte puts on distinct keys under its own prefix
``huge-puts``      400 puts of 4 MiB on its own estimate key
``fake-start``     its start event claims 1 iteration and a 10-point grid
``t-poison``       a detect at t = 2^62 (invalid) and at t = 10^7 (far ahead)
``vanish``         exits as the swarm forms: robot 1 lost entirely (the yardstick)
``short-start``    holds the token that says it went on without some of the swarm
                   (--min-robots) from the start, though nobody is missing
``copied-key``     not a fault but its victim: the genuine robot whose key a second
                   session holds; it asks whether its id is taken only once the copy's
                   token reaches it (the second-session test's order), then runs honestly
=================  ====================================================================

Several at once: ``--fault a,b`` (with both sample faults, every other iteration each).

Whatever fault it has, it exits (status 3: it is lost, to local.sh) once every other robot
has left, and writes what it did to ``--fault-report`` (JSON).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

from agent.runinfo import RunInputs, start_event
from swarm.link.transport import RobotSpec
from swarm.transports import zenoh as base
from swarm.wire import keys
from swarm.wire.codec import pack_validated
from swarm.wire.messages import (
    CONSENSUS,
    DETECT,
    ESTIMATE,
    RUN,
    SAMPLES,
    SOURCES,
    STATE,
    Message,
    pack_array,
    run_event_info,
)

FAULTS = (
    "detect-scan",
    "fake-sources",
    "gossip-extreme",
    "sample-extreme",
    "sample-flood",
    "stall",
    "slow-walk",
    "key-flood",
    "huge-puts",
    "fake-start",
    "t-poison",
    "vanish",
    "short-start",
    "copied-key",
)


class FaultyTransport(base.ZenohTransport):
    """A ZenohTransport whose publishes and requests go through :attr:`fault`."""

    faults: frozenset[str] = frozenset()
    report: Path | None = None

    def _note(self, what: str, n: int = 1) -> None:
        self.did[what] += n

    def _write_report(self) -> None:
        if self.report is not None:
            self.report.write_text(json.dumps(dict(self.did)))

    async def __aenter__(self) -> FaultyTransport:
        self.did: Counter[str] = Counter()
        self.found: dict[int, tuple[float, float]] = {}
        self.scans = 0
        await super().__aenter__()
        if "short-start" in self.faults:  # undeclared as our own when we leave
            self._short = self.session.liveliness().declare_token(
                keys.short_start(self.run, self.robot_id)
            )
            self._note("short tokens")
        return self

    async def __aexit__(self, *exc: object) -> None:
        self._write_report()
        await super().__aexit__(*exc)

    async def wait_for_swarm(self, timeout: float, min_robots: int | None = None):
        missing = await super().wait_for_swarm(timeout, min_robots)
        if "vanish" in self.faults:
            self._note("vanished")
            self._write_report()
            os._exit(3)
        if self.faults - {"copied-key"}:
            asyncio.get_running_loop().create_task(self._until_alone())
        if "key-flood" in self.faults:
            for k in range(100_000):
                kind = "consensus" if k % 2 else "flood"
                self.session.put(f"{keys.prefix(self.run)}/robot/{self.robot_id}/{kind}/{k}", b"x")
            self._note("puts", 100_000)
        if "huge-puts" in self.faults:
            key = f"{keys.prefix(self.run)}/robot/{self.robot_id}/{ESTIMATE}"
            for _ in range(400):
                self.session.put(key, bytes(4 * 2**20 - 2**10))
            self._note("puts", 400)
        return missing

    def _id_in_use(self) -> bool:
        if "copied-key" not in self.faults:
            return super()._id_in_use()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if super()._id_in_use():
                return True
            time.sleep(0.05)
        return False

    async def _until_alone(self) -> None:
        """Exit once every other robot has left: a stalled robot would otherwise hold its
        token for ever, and the run never end."""
        while self.alive() - {self.robot_id}:
            await asyncio.sleep(0.2)
        self._write_report()
        os._exit(3)

    async def publish(self, msg: Message) -> None:
        f = self.faults
        if "stall" in f and msg.kind != RUN:
            self._note("withheld")
            await asyncio.sleep(3600)  # until _until_alone ends the process
        if "slow-walk" in f and msg.kind != RUN:
            self._note("delayed")
            await asyncio.sleep(2.2)
        flood = msg.t % 2 or "sample-extreme" not in f  # with both: every other iteration
        if "fake-sources" in f and msg.kind == SOURCES:
            ids = [0, 1, 2, *range(100, 164)]
            positions = [(0.5, 0.5)] * 3 + [(1.0 + k % 8, 1.0 + k // 8) for k in range(64)]
            msg = replace(msg, body={**msg.body, "ids": ids, "positions": positions})
            self._note("fake claims", len(ids))
        elif "detect-scan" in f and msg.kind == SOURCES and self.found:
            known = dict(zip(msg.body["ids"], msg.body["positions"], strict=True)) | self.found
            body = {**msg.body, "ids": list(known), "positions": list(known.values())}
            msg = replace(msg, body=body)
        elif "gossip-extreme" in f and msg.kind == CONSENSUS:
            n = len(msg.body["values"]) // 8
            values = np.full(n, 1.7e308 * (-1) ** msg.r)
            msg = replace(msg, body={**msg.body, "values": pack_array(values)})
            self._note("extreme gossip")
        elif "sample-flood" in f and msg.kind == SAMPLES and flood and msg.t < 20:
            owners = [j for j in range(self.n_robots) if j != self.robot_id] * 15_000
            body = {"points": [self._where] * len(owners), "values": [0.1] * len(owners)}
            msg = replace(msg, body={**body, "owners": owners})  # 15 000 for each peer
            self._note("flooding samples")
        elif "sample-extreme" in f and msg.kind == SAMPLES:
            peers = [j for j in range(self.n_robots) if j != self.robot_id]
            owners = list(msg.body["owners"]) or peers
            points = list(msg.body["points"]) or [self._where] * len(owners)
            body = {"points": points, "values": [1e300] * len(points), "owners": owners}
            msg = replace(msg, body=body)
            self._note("extreme samples")
        elif "fake-start" in f and msg.kind == RUN and msg.body["event"] == "start":
            genuine = RunInputs.from_dict(run_event_info(msg))
            fake = replace(genuine, max_iters=1, settings=replace(genuine.settings, grid_size=10))
            msg = start_event(self.robot_id, fake)
            self._note("fake start")
        if msg.kind == STATE:
            self._where = msg.body["position"]
        await super().publish(msg)

    async def request(self, msg: Message, timeout: float) -> Message | None:
        if msg.kind == DETECT and "detect-scan" in self.faults:
            await self._scan(msg, timeout)
        if msg.kind == DETECT and "t-poison" in self.faults and not self.did["poisoned"]:
            self._note("poisoned")
            absurd = Message(DETECT, self.robot_id, 2**62, body=msg.body)
            self.session.get(
                keys.field_query(self.run, DETECT, self.robot_id), payload=pack_validated(absurd)
            )
            await super().request(replace(msg, t=10**7), timeout)
        return await super().request(msg, timeout)

    async def _scan(self, msg: Message, timeout: float) -> None:
        (x0, x1), (y0, y1) = self.bounds or ((0.0, 10.0), (0.0, 10.0))
        for _ in range(24):
            self.scans += 1
            i = self.scans % 400
            where = (x0 + (x1 - x0) * (0.5 + i % 20) / 20, y0 + (y1 - y0) * (0.5 + i // 20) / 20)
            claim = Message(DETECT, self.robot_id, 1000 * self.scans, body={"position": where})
            reply = await super().request(claim, timeout)
            self._note("scan queries")
            if reply is not None and reply.body["id"] is not None:
                self.found[reply.body["id"]] = tuple(reply.body["position"])
                self._note("scan hits")


def _faults(text: str) -> frozenset[str]:
    names = frozenset(text.split(","))
    if not names <= set(FAULTS):
        raise argparse.ArgumentTypeError(f"faults are {', '.join(FAULTS)}; got {text!r}")
    return names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    base.add_arguments(parser)
    parser.add_argument(
        "--fault", type=_faults, required=True, help="what goes wrong: NAME[,NAME...]"
    )
    parser.add_argument("--fault-report", type=Path, help="write what it did here (JSON)")


def open_transport(args: argparse.Namespace, spec: RobotSpec) -> FaultyTransport:
    transport = base.open_transport(args, spec, FaultyTransport)
    assert isinstance(transport, FaultyTransport)
    transport.faults, transport.report = args.fault, args.fault_report
    transport._where = spec.bounds[0][0], spec.bounds[1][0]
    return transport
