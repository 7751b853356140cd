"""Opening and closing Zenoh sessions the same way in every process of a run.

zenoh-python 1.x has no asyncio API: callbacks run on Zenoh's own threads.
:class:`Intake` (samples, bounded) and :func:`alive_to_loop` (liveliness
changes) are the bridges used everywhere: they copy what the sample says out
and hand it to the event loop with ``call_soon_threadsafe``, so nothing runs on
Zenoh's thread and nothing calls Zenoh from a callback.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import zenoh

from swarm.cliutil import one_line
from swarm.link.transport import TransportSetupError, TransportStats
from swarm.net import pki, zsecurity
from swarm.wire.messages import MAX_MESSAGE_BYTES

ENCODING = zenoh.Encoding("application/msgpack;dias.v1")
"""The Zenoh encoding of every msgpack payload of a run (swarm.wire.codec)."""


MAX_PENDING_BYTES = 32 * 2**20
"""Bytes handed from Zenoh's threads to the event loop and not yet read; more is dropped."""


CLIENT_WAIT_S = 30.0
"""How long a client (--mode client) waits at the start for a router to connect to (Zenoh
retries meanwhile); a router started a little later, say on another host, is no error."""


class ZenohSetupError(TransportSetupError):
    """The Zenoh configuration is invalid or the session could not be opened."""


def make_config(
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    config_file: str | os.PathLike[str] | None = None,
    *,
    certs: Path | None = None,
    identity: str | None = None,
    run: str | None = None,
    ros: tuple[int, str] | None = None,
    mode: str = "peer",
) -> zenoh.Config:
    """A ``mode`` (peer, client, router) config: multicast scouting off, explicit endpoints,
    bounded messages.

    Multicast scouting would reach out over the default interface, so parallel
    runs on one machine could find each other; runs are joined by endpoints
    instead (gossip scouting, on by default, then forms a full mesh from one
    seed).  With ``certs`` (a folder made by dias-certs), the session uses
    mutual TLS as ``identity`` and the access rules of ``run``
    (swarm.net.zsecurity); with ``ros`` (domain, namespace), the robot's ROS 2 topics
    too.  A ``config_file`` (JSON5, Zenoh's own format) is the
    base for anything else, for example a router; the rest is applied on top.
    """
    try:
        if config_file is not None:
            cfg = zenoh.Config.from_file(str(config_file))
        else:
            cfg = zenoh.Config()
            cfg.insert_json5("scouting/multicast/enabled", "false")
        if config_file is None or mode != "peer":
            cfg.insert_json5("mode", json.dumps(mode))
        # Zenoh reassembles up to 1 GiB by default; nothing of ours is near this.  (Measured on
        # 1.10.2: not enforced on loopback TCP, so Intake's caps are what holds.)
        cfg.insert_json5("transport/link/rx/max_message_size", str(MAX_MESSAGE_BYTES + 4096))
        if listen or config_file is None:
            # Zenoh's default is to listen on tcp/[::]:0, every interface, in the clear; a
            # process that only connects (the recorder) reaches its peers by itself.
            cfg.insert_json5("listen/endpoints", json.dumps(list(listen)))
        if connect:
            cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
        if mode == "client":  # a client cannot open without its router: wait for it to come
            cfg.insert_json5("connect/timeout_ms", str(int(CLIENT_WAIT_S * 1000)))
    except Exception as e:  # zenoh raises ZError and others for bad files or endpoints
        raise ZenohSetupError(f"invalid Zenoh configuration: {one_line(e)}") from None
    if certs is not None:
        if identity is None or run is None:
            raise ValueError("a secure config needs the identity and the run")
        try:
            zsecurity.check_tls_endpoints([*listen, *connect])
            for path, value in zsecurity.secure_sections(certs, identity, run, ros).items():
                cfg.insert_json5(path, value)
        except pki.CertificateError as e:
            raise ZenohSetupError(f"--certs {certs}: {e}") from None
        except Exception as e:
            raise ZenohSetupError(f"invalid secure configuration: {one_line(e)}") from None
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


class Intake:
    """Bounded hand-off of samples from Zenoh's threads to ``handle`` on the loop.

    A sample larger than ``max_bytes`` is dropped unread (``stats.oversized``), and so is
    any sample arriving while ``max_pending`` bytes already wait for the loop, or a
    quarter of that from its sender (``stats.overflow``): a flood then costs a bounded
    amount of memory, however fast it comes, and one sender cannot crowd the others out.
    ``admit(key, size)``, if given, may refuse a sample too (it counts its own refusals).
    All checks happen on Zenoh's thread, before the payload is copied.
    """

    def __init__(
        self,
        loop: asyncio.AbstractEventLoop,
        handle: Callable[[str, bytes], Any],
        stats: TransportStats,
        max_pending: int = MAX_PENDING_BYTES,
        sender_of: Callable[[str], int | None] = lambda key: None,
        admit: Callable[[str, int], bool] | None = None,
    ) -> None:
        self.loop = loop
        self.handle = handle
        self.stats = stats
        self.max_pending = max_pending
        self.sender_of = sender_of  # who a key names, to count a drop against
        self.admit = admit
        self.pending = 0
        self._from: dict[int | None, int] = {}  # bytes waiting, per sender
        self._lock = threading.Lock()

    def callback(self, max_bytes: int) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            n = len(sample.payload)
            key = str(sample.key_expr)
            sender = self.sender_of(key)
            with self._lock:
                waiting = self._from.get(sender, 0)
                if n > max_bytes:
                    self.stats.reject(sender, "oversized")
                    return
                if self.pending + n > self.max_pending or waiting + n > self.max_pending // 4:
                    self.stats.reject(sender, "overflow")
                    return
                if self.admit is not None and not self.admit(key, n):
                    return
                self.pending += n
                self._from[sender] = waiting + n
            call_on_loop(self.loop, self._deliver, key, sender, sample.payload.to_bytes())

        return on_sample

    def _deliver(self, key: str, sender: int | None, data: bytes) -> None:
        with self._lock:
            self.pending -= len(data)
            left = self._from[sender] - len(data)
            if left:
                self._from[sender] = left
            else:
                del self._from[sender]
        self.handle(key, data)


def alive_to_loop(loop: asyncio.AbstractEventLoop, handle: Callable[[str, bool], Any]):
    """A liveliness subscriber's callback that forwards (key, alive) to ``handle`` on
    ``loop``: alive is True when the token appears, False when it goes."""

    def callback(sample: zenoh.Sample) -> None:
        call_on_loop(loop, handle, str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

    return callback


MODES = ("peer", "client")
"""--mode: a peer (reaches the others itself) or a client of a router (dias-router)."""


def add_zenoh_arguments(
    p, *, default_run: str | None = None, title: str = "network", mode: bool = True
) -> None:
    """--run, --listen, --connect, --certs, --zenoh-config and (unless the command has a
    --mode of its own) --mode, the same for every process."""
    g = p.add_argument_group(title)
    if mode:
        g.add_argument(
            "--mode",
            choices=MODES,
            default="peer",
            help="peer: reach the others directly (one --connect seed, then gossip finds "
            "them); client: talk only through the router(s) given with --connect "
            "(dias-router), for robots that cannot reach each other (default peer)",
        )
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
        "--certs",
        type=Path,
        metavar="DIR",
        help="the run's certificates (made by dias-certs): mutual TLS and access rules, so "
        "only the run's identities can connect, each only as itself; endpoints must then "
        "be tls/HOST:PORT.  Without it the process is open to anyone who can reach it",
    )
    g.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="a Zenoh JSON5 config file for anything else (a router, scouting); "
        "--listen/--connect/--certs are applied on top of it",
    )


def config_from_args(args, identity: str, **kwargs: Any) -> zenoh.Config:
    """The session config of a process holding ``identity``, from add_zenoh_arguments'
    (``kwargs``: make_config's ``ros`` and ``mode``; the mode is --mode's by default)."""
    kwargs.setdefault("mode", getattr(args, "mode", "peer"))
    return make_config(
        args.listen,
        args.connect,
        args.zenoh_config,
        certs=args.certs,
        identity=identity,
        run=args.run,
        **kwargs,
    )


def warn_if_insecure(args, identity: str) -> None:
    """On stderr (unless ``--quiet``), once a process is past its input checks: it runs
    without certificates."""
    if args.certs is None and not getattr(args, "quiet", False):
        print(
            f"warning: {identity} runs without --certs: anyone who can reach it can read and "
            "forge the run's messages",
            file=sys.stderr,
        )
