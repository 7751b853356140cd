"""A transport defined outside the package: a one-robot swarm with its field in process.

With this folder on ``PYTHONPATH``,

    dias-agent --transport solo_transport --id 0 --robots 1 --set paper3 --trial 0

runs one robot whose measure, detect and status requests are answered by an
in-process :class:`fieldsim.service.FieldService` (the same ground truth and
seeded noise as ``dias-fieldsim``): no network, no other process.  This file
is the whole backend: the two functions of swarm.transports (``add_arguments``
and ``open_transport``) and the Transport they open (tests/test_swarm/test_transports.py).
"""

from __future__ import annotations

import argparse

from fieldsim.cli_args import load_scenario
from fieldsim.service import FieldService
from swarm.link.endpoint import Endpoint
from swarm.link.loss import LossModel
from swarm.link.transport import RobotSpec
from swarm.wire.codec import encode
from swarm.wire.geometry import Bounds
from swarm.wire.messages import REQUEST_KINDS, Message


class SoloTransport(Endpoint):
    """Robot 0 of a swarm of one; the field is a method call away."""

    label = "a solo swarm"

    def __init__(self, service: FieldService, *, loss: LossModel, bounds: Bounds) -> None:
        super().__init__(0, 1, loss, bounds)
        self.service = service

    # lifecycle: nobody else to meet
    async def __aenter__(self) -> SoloTransport:
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        return None

    async def wait_for_swarm(self, timeout: float, min_robots: int | None = None):
        return frozenset()

    def alive(self) -> frozenset[int]:
        return frozenset({0})

    async def publish(self, msg: Message) -> None:
        """Nobody to deliver to; still checked and encoded as if a peer were listening."""
        self._check_publish(msg)
        encode(msg, n_robots=1)
        self.stats.published += 1

    async def request(self, msg: Message, timeout: float) -> Message | None:
        """The field's answer, through the codec both ways like any other transport's."""
        if msg.kind not in REQUEST_KINDS:
            raise ValueError(f"{msg.kind!r} is not a request kind")
        received = self._decode(encode(msg, n_robots=1))  # what the field would receive
        reply = None if received is None else self.service.handle(received)
        if reply is None:
            self.stats.timeouts += 1
            return None
        return self._reply(msg, encode(reply, n_robots=1))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("solo field (--transport solo_transport)")
    g.add_argument(
        "--found-radius",
        type=float,
        metavar="D",
        help="override the scenario's found radius d for the in-process field",
    )


def open_transport(args: argparse.Namespace, spec: RobotSpec) -> SoloTransport:
    if (spec.robot_id, spec.n_robots) != (0, 1):
        raise ValueError(
            f"solo_transport runs a swarm of one: use --id 0 --robots 1 "
            f"(got robot {spec.robot_id} of {spec.n_robots})"
        )
    scenario = load_scenario(args)
    if args.found_radius is not None:
        scenario = scenario.with_found_radius(args.found_radius)
    return SoloTransport(FieldService(scenario, args.seed), loss=spec.loss, bounds=spec.bounds)
