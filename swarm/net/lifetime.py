"""When a run's helpers (the field, the recorder, a router) stop by themselves.

A run ends when its robots leave: each one's liveliness token goes when it finishes, dies
or is stopped.  A helper started by hand would otherwise serve an ended run forever, so
by default it stops once a robot has been seen and none has been there for ``--grace``
seconds: long enough for a robot restarted with ``--rejoin``, or one let in late
(``--min-robots``), to come back.  ``--stay`` keeps it until a signal.  (Started by
dias-launch, a helper also gets SIGTERM when the launcher is gone.)
"""

from __future__ import annotations

import argparse
import asyncio
from collections.abc import Callable

import zenoh

from swarm.cliutil import number
from swarm.net.zsession import alive_to_loop
from swarm.wire import keys

GRACE_S = 10.0
"""How long a helper waits, by default, after the last robot left, for one to come back."""


def add_lifetime_arguments(p: argparse.ArgumentParser, what: str) -> None:
    """--grace and --stay."""
    g = p.add_argument_group("lifetime")
    g.add_argument(
        "--grace",
        type=number(0, 86_400),
        default=GRACE_S,
        metavar="S",
        help=f"{what} once a robot has been seen and every robot has been gone for S seconds "
        f"(a late or restarted robot cancels it; default {GRACE_S:g})",
    )
    g.add_argument(
        "--stay",
        action="store_true",
        help="do not stop when the robots have gone: run until SIGINT or SIGTERM",
    )


class RunEnd:
    """Sets ``stop`` ``grace`` seconds after the last robot left, unless one comes back or
    ``stay``; call :meth:`robot` on every change of a robot's token, on the loop."""

    def __init__(self, stop: asyncio.Event, grace: float, stay: bool = False) -> None:
        self.stop = stop
        self.grace = grace
        self.stay = stay
        self.present: set[int] = set()
        self.seen_robots: set[int] = set()
        self._timer: asyncio.TimerHandle | None = None

    def robot(self, who: int, alive: bool) -> None:
        if alive:
            self.present.add(who)
            self.seen_robots.add(who)
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None
            return
        self.present.discard(who)
        if self.seen_robots and not self.present and not self.stay and self._timer is None:
            self._timer = asyncio.get_running_loop().call_later(self.grace, self.stop.set)


def watch_robots(
    session: zenoh.Session, run: str, handle: Callable[[int, bool], None]
) -> zenoh.LivelinessSubscriber:
    """``handle(robot, alive)`` on the running loop for every change of a robot's token of
    ``run`` (those already there first: history)."""

    def on_token(key: str, alive: bool) -> None:
        who = keys.parse_alive(key)
        if isinstance(who, int):
            handle(who, alive)

    loop = asyncio.get_running_loop()
    return session.liveliness().declare_subscriber(
        f"{keys.prefix(run)}/alive/*", alive_to_loop(loop, on_token), history=True
    )
