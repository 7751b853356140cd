"""The live view: the viewer's channels over the Foxglove WebSocket protocol, and a page.

``foxglove-sdk``'s server speaks the protocol (subprotocol ``foxglove.sdk.v1``; Foxglove
and our page connect to it), but it answers nothing else, so it listens on a free loopback
port inside and :class:`dias.view.front.Front` owns the port the user names (and decides
who may use it): a WebSocket upgrade is passed through to the SDK's server byte for byte
(for a client offering only the protocol's older name, ``foxglove.websocket.v1``, with the
name changed in the handshake), a plain ``GET /`` gets the page (dias/view/page.html, no
build step, nothing fetched).

Nothing here can slow a swarm.  With no client subscribed a packet is dropped at once by
the SDK; a slow client has a queue of :data:`BACKLOG` messages, the oldest dropped when it
is full, and the front relays with bounded buffers.
"""

from __future__ import annotations

import argparse
import asyncio
import threading
import time
from collections.abc import Iterable

import foxglove
from foxglove.websocket import ChannelView, Client, ServerListener

from dias.view.draw import Packet, channels
from dias.view.front import Front

BACKLOG = 256
"""Messages queued per client before the oldest are dropped: about 40 frames."""


class ViewError(RuntimeError):
    """The view cannot start (its port is taken, say); the message is one line."""


def view_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` (HOST defaults to 127.0.0.1), for argparse."""
    host, _, port = text.rpartition(":")
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"expected [HOST:]PORT, PORT in 1-65535, got {text!r}")
    return host.strip("[]") or "127.0.0.1", int(port)


def add_view_argument(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--view [HOST:]PORT``, ``--no-wait`` and :func:`add_view_access`'s, one help text
    for every command that serves the view of a run."""
    p.add_argument(
        "--view",
        type=view_address,
        metavar="[HOST:]PORT",
        help="serve the run live on PORT (host 127.0.0.1 unless given): Foxglove connects "
        "to ws://HOST:PORT, a browser opens http://HOST:PORT/; the run waits for a viewer",
    )
    p.add_argument(
        "--no-wait",
        action="store_true",
        help="with --view, start at once instead of waiting for a viewer to subscribe",
    )
    add_view_access(p)


def add_view_access(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--view-name`` and ``--view-origin``: who besides the loopback page may use a view."""
    p.add_argument(
        "--view-name",
        action="append",
        default=[],
        metavar="NAME",
        help="with --view, a host name the view may be reached by besides localhost and IP "
        "addresses (a request naming another Host is refused: DNS rebinding); repeatable",
    )
    p.add_argument(
        "--view-origin",
        action="append",
        default=[],
        metavar="ORIGIN",
        help="with --view, a web page allowed to connect besides the view's own, e.g. "
        "https://app.foxglove.dev for Foxglove's web app (any other page the operator's "
        "browser opens is refused: it would read the true field); repeatable",
    )


def open_view(address: tuple[str, int], args: argparse.Namespace, name: str) -> LiveView:
    """The view on ``address`` with :func:`add_view_access`'s names and origins."""
    return LiveView(*address, name=name, names=args.view_name, origins=args.view_origin)


SETTLE_S = 0.5
"""After a viewer's first subscription, how long it has to subscribe to its other channels;
and at the end, how long the last messages and the close have to reach it."""


class _Viewers(ServerListener):
    """Tells when a viewer first subscribes, and whether one is still connected."""

    def __init__(self) -> None:
        self.subscribed = threading.Event()
        self.subscriptions: dict[int, int] = {}  # client id -> its channels

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.subscriptions[client.id] = self.subscriptions.get(client.id, 0) + 1
        self.subscribed.set()

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        left = self.subscriptions.pop(client.id, 0) - 1
        if left > 0:
            self.subscriptions[client.id] = left


class LiveView:
    """The SDK's server and its front on ``host:port``; :meth:`sink` feeds it packets.
    Every viewer channel is advertised at once, so a viewer can subscribe before the first
    frame (:meth:`wait_for_viewer`)."""

    def __init__(
        self,
        host: str,
        port: int,
        *,
        name: str = "dias",
        names: Iterable[str] = (),
        origins: Iterable[str] = (),
    ) -> None:
        self.context = foxglove.Context()
        self._viewers = _Viewers()
        try:
            self._server = foxglove.start_server(
                name=name,
                host="127.0.0.1",
                port=0,
                context=self.context,
                message_backlog_size=BACKLOG,
                server_listener=self._viewers,
            )
        except Exception as e:  # the SDK raises its own error types
            raise ViewError(f"cannot start the Foxglove server: {e}") from None
        try:
            self.front = Front(host, port, self._server.port, names, origins)
        except OSError as e:
            self._server.stop()
            raise ViewError(f"cannot serve the view on {host}:{port}: {e.strerror or e}") from None
        self._channels: dict[str, foxglove.Channel] = {}
        for p in channels():
            self.declare(p)

    def wait_for_viewer(self, stop: threading.Event | asyncio.Event | None = None) -> bool:
        """Block until a viewer has subscribed (and had :data:`SETTLE_S` for its other
        channels), or ``stop`` is set; returns whether a viewer came."""
        while not self._viewers.subscribed.wait(0.2):
            if stop is not None and stop.is_set():
                return False
        time.sleep(SETTLE_S)
        return True

    @property
    def url(self) -> str:
        """The page, with the operator's key to the reserved slot."""
        return f"http://{self.front.address}/?operator={self.front.token}"

    @property
    def ws_url(self) -> str:
        return f"ws://{self.front.address}/?operator={self.front.token}"

    def declare(self, p: Packet) -> foxglove.Channel:
        """The channel of ``p``'s topic, advertised to viewers with its schema on first use."""
        channel = self._channels.get(p.topic)
        if channel is None:
            s = p.schema
            schema = foxglove.Schema(name=s.name, encoding=s.encoding, data=s.data)
            channel = foxglove.Channel(
                p.topic, schema=schema, message_encoding=p.encoding, context=self.context
            )
            self._channels[p.topic] = channel
        return channel

    def sink(self, p: Packet, ns: int) -> None:
        """Log one packet on its channel; with no viewer subscribed, the SDK drops it."""
        self.declare(p).log(p.data, log_time=ns)

    def close(self) -> None:
        """Stop serving.  With a viewer connected, its last messages get :data:`SETTLE_S` to
        leave, then the SDK closes its connection with a handshake that the front relays;
        only then does the front drop what is left (closing it first reset the SDK's
        connections, which the SDK logged as an error)."""
        if self._viewers.subscriptions:
            time.sleep(SETTLE_S)
        self._server.stop()
        self.front.close()
