"""The simulated robot of the paper: the authors' double integrator, sensing through the
field server (``measure``, ``detect`` and ``confirm`` requests over the transport).

The in-process swarm and ``dias-agent`` both drive it, so a run is the same, bit for
bit, in either.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence

import numpy as np

from agent.control.dynamics import DoubleIntegrator
from agent.estimate.grid import Grid
from agent.settings import Settings
from swarm.link.transport import Transport
from swarm.wire.messages import CONFIRM, DETECT, MEASURE, Message


class FieldLink:
    """Requests to the field server (the simulation's world): the answers, or None if it
    gave none in time (counted by the transport as a timeout), for a robot carries on
    without them, as a real one would with a sensor that did not answer."""

    def __init__(self, robot_id: int, transport: Transport, timeout: float) -> None:
        self.id = robot_id
        self.transport = transport
        self.timeout = timeout

    async def ask(self, kind: str, t: int, body: dict) -> Mapping | None:
        reply = await self.transport.request(Message(kind, self.id, t, body=body), self.timeout)
        return None if reply is None else reply.body

    async def measure(self, t: int, where: tuple[float, float]) -> float | None:
        """The field's value at ``where``, or None: unanswered, or refused (a position or
        time the field says this robot cannot be at, counted as ``refused``)."""
        body = await self.ask(MEASURE, t, {"position": where})
        if body is not None and body["value"] is None:
            self.transport.stats.refused += 1
        return None if body is None else body["value"]

    async def detect(self, t: int, where: tuple[float, float]):
        """The source the field says is at ``where`` (id, position), or None."""
        body = await self.ask(DETECT, t, {"position": where})
        if body is None or body["id"] is None:
            return None
        return int(body["id"]), tuple(body["position"])

    async def confirm(
        self, t: int, ids: Sequence[int], positions: Sequence[tuple[float, float]]
    ) -> Mapping | None:
        return await self.ask(CONFIRM, t, {"ids": ids, "positions": positions})


class SimBody:
    """A simulated robot: its state, stepped by ``dynamics``; its senses, the field's."""

    def __init__(
        self,
        robot_id: int,
        start: tuple[float, float],
        grid: Grid,
        transport: Transport,
        timeout: float,
        dynamics: DoubleIntegrator | None = None,
    ) -> None:
        """``start`` in metres; ``timeout``: how long a request to the field may take."""
        self.id = robot_id
        self.grid = grid
        self.field = FieldLink(robot_id, transport, timeout)
        self.dynamics = dynamics or DoubleIntegrator()
        self._state = np.concatenate([grid.to_unit(start), np.zeros(2)])

    @property
    def state(self) -> np.ndarray:
        return self._state

    def _where(self) -> tuple[float, float]:
        return tuple(self.grid.from_unit(self._state[:2]))

    async def sense(self, t: int) -> float | None:
        return await self.field.measure(t, self._where())

    async def move(self, u: np.ndarray, target: np.ndarray | None) -> bool:
        state = self.dynamics.confine(self.dynamics.step(self._state, u))
        if not np.all(np.isfinite(state)):
            return False
        self._state = state
        return True

    def hold(self) -> None:
        """Stop where it is (a control that was not finite)."""
        self._state = np.concatenate([self._state[:2], np.zeros(2)])

    async def detect(self, t: int) -> tuple[int, tuple[float, float]] | None:
        return await self.field.detect(t, self._where())

    async def confirm(
        self, t: int, ids: Sequence[int], positions: Sequence[tuple[float, float]]
    ) -> Mapping | None:
        return await self.field.confirm(t, ids, positions)

    def close(self) -> None:
        """Nothing to let go of (the transport is the process's)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The simulated robot has no options of its own (the scenario places it)."""


def open_body(
    args: argparse.Namespace,
    robot_id: int,
    start: tuple[float, float],
    grid: Grid,
    transport: Transport,
    settings: Settings,
) -> SimBody:
    return SimBody(robot_id, start, grid, transport, settings.timeout)
