"""Opening and closing Zenoh sessions the same way in every process of a run.

zenoh-python 1.x has no asyncio API: callbacks run on Zenoh's own threads.
:func:`to_loop` (samples) and :func:`alive_to_loop` (liveliness changes) are
the bridges used everywhere: they copy what the sample says out and hand it to
the event loop with ``call_soon_threadsafe``, so nothing runs on Zenoh's
thread and nothing calls Zenoh from a callback.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
from collections.abc import Callable, Sequence
from typing import Any

import zenoh

from swarm.cliutil import one_line
from swarm.transport import TransportSetupError

ENCODING = zenoh.Encoding("application/msgpack;dias.v1")
"""The Zenoh encoding of every msgpack payload of a run (swarm.codec)."""


class ZenohSetupError(TransportSetupError):
    """The Zenoh configuration is invalid or the session could not be opened."""


def make_config(
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    config_file: str | os.PathLike[str] | None = None,
) -> zenoh.Config:
    """Peer-mode config: multicast scouting off, explicit endpoints.

    Multicast scouting would reach out over the default interface, so parallel
    runs on one machine could find each other; runs are joined by endpoints
    instead (gossip scouting, on by default, then forms a full mesh from one
    seed).  A ``config_file`` (JSON5, Zenoh's own format) is the base for
    anything else, for example TLS or a router; endpoints given on the command
    line are applied on top of it.
    """
    try:
        if config_file is not None:
            cfg = zenoh.Config.from_file(str(config_file))
        else:
            cfg = zenoh.Config()
            cfg.insert_json5("mode", '"peer"')
            cfg.insert_json5("scouting/multicast/enabled", "false")
        if listen:
            cfg.insert_json5("listen/endpoints", json.dumps(list(listen)))
        if connect:
            cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    except Exception as e:  # zenoh raises ZError and others for bad files or endpoints
        raise ZenohSetupError(f"invalid Zenoh configuration: {one_line(e)}") from None
    return cfg


def open_session(cfg: zenoh.Config) -> zenoh.Session:
    try:
        return zenoh.open(cfg)
    except Exception as e:
        raise ZenohSetupError(f"cannot open a Zenoh session: {one_line(e)}") from None


async def close_session(session: zenoh.Session) -> None:
    """Close without blocking the loop (a session left open hangs the interpreter at exit)."""
    if not session.is_closed():
        await asyncio.to_thread(session.close)


def call_on_loop(loop: asyncio.AbstractEventLoop, handle: Callable[..., Any], *args: Any) -> None:
    """From a Zenoh thread: ``handle(*args)`` on ``loop``, unless the loop has closed (the
    process is shutting down)."""
    with contextlib.suppress(RuntimeError):
        loop.call_soon_threadsafe(handle, *args)


def to_loop(loop: asyncio.AbstractEventLoop, handle: Callable[[str, bytes], Any]):
    """A Zenoh sample callback that forwards (key, payload bytes) to ``handle`` on ``loop``."""

    def callback(sample: zenoh.Sample) -> None:
        call_on_loop(loop, handle, str(sample.key_expr), sample.payload.to_bytes())

    return callback


def alive_to_loop(loop: asyncio.AbstractEventLoop, handle: Callable[[str, bool], Any]):
    """A liveliness subscriber's callback that forwards (key, alive) to ``handle`` on
    ``loop``: alive is True when the token appears, False when it goes."""

    def callback(sample: zenoh.Sample) -> None:
        call_on_loop(loop, handle, str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

    return callback


def add_zenoh_arguments(p, *, default_run: str | None = None, title: str = "network") -> None:
    """--run, --listen, --connect and --zenoh-config, the same for every process."""
    g = p.add_argument_group(title)
    g.add_argument(
        "--run",
        default=default_run,
        required=default_run is None,
        metavar="NAME",
        help="the run's name; every key is under dias/NAME/, so runs sharing a network "
        "stay apart" + (f" (default {default_run})" if default_run else ""),
    )
    g.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)",
    )
    g.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint of a peer to join, e.g. tcp/127.0.0.1:7447 (repeatable); "
        "one seed is enough, the peers then find each other",
    )
    g.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="a Zenoh JSON5 config file for anything else (TLS, a router, scouting); "
        "--listen/--connect are applied on top of it",
    )


def config_from_args(args) -> zenoh.Config:
    return make_config(args.listen, args.connect, args.zenoh_config)
