"""The live view: the viewer's channels over the Foxglove WebSocket protocol, and a page.

``foxglove-sdk``'s server speaks the protocol (subprotocol ``foxglove.sdk.v1``; Foxglove
and our page connect to it), but it answers nothing else, so it listens on a free loopback
port inside and :class:`Front` owns the port the user names: a WebSocket upgrade is passed
through to the SDK's server byte for byte (for a client offering only the protocol's older
name, ``foxglove.websocket.v1``, with the name changed in the handshake), a plain
``GET /`` gets the page (dias/view/page.html, no build step, nothing fetched).

Nothing here can slow a swarm.  With no client subscribed a packet is dropped at once by
the SDK; a slow client has a queue of :data:`BACKLOG` messages, the oldest dropped when it
is full; the front relays with bounded buffers, so a stuck browser backs up into that queue,
never into the process that logs.  The front runs its own event loop on a thread.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import socket
import threading
import time
from importlib import resources

import foxglove
from foxglove.websocket import ChannelView, Client, ServerListener

from dias.view.draw import Packet, channels

BACKLOG = 256
"""Messages queued per client before the oldest are dropped: about 40 frames."""
MAX_CLIENTS = 16
MAX_HEAD = 16 * 1024
"""Largest request head the front reads; a larger one gets 431 and is closed."""
HEAD_TIMEOUT_S = 10.0
SDK, LEGACY = "foxglove.sdk.v1", "foxglove.websocket.v1"
"""The SDK's server speaks only the first; clients of the protocol's older name (older
Lichtblick releases, PlotJuggler, clients written for foxglove_bridge 0.8) offer only the
second.  The two are one protocol under two names, so the front renames it in the
handshake, and such a client connects too."""


class ViewError(RuntimeError):
    """The view cannot start (its port is taken, say); the message is one line."""


def view_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` (HOST defaults to 127.0.0.1), for argparse."""
    host, _, port = text.rpartition(":")
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"expected [HOST:]PORT, PORT in 1-65535, got {text!r}")
    return host.strip("[]") or "127.0.0.1", int(port)


def add_view_argument(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--view [HOST:]PORT`` and ``--no-wait``, one help text for every command that serves
    the view of a run."""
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


def page() -> bytes:
    """The static page, as shipped with the package."""
    return resources.files("dias.view").joinpath("page.html").read_bytes()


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

    def __init__(self, host: str, port: int, *, name: str = "dias") -> None:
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
            self.front = Front(host, port, self._server.port)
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
        return f"http://{self.front.host}:{self.front.port}/"

    @property
    def ws_url(self) -> str:
        return f"ws://{self.front.host}:{self.front.port}"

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


class Front:
    """``host:port``: the page on GET, WebSocket upgrades relayed to ``inner`` (loopback)."""

    def __init__(self, host: str, port: int, inner: int) -> None:
        self.host, self.inner = host, inner
        self._page = page()
        # bound here, in the caller's thread, so a taken port is the caller's error at once
        sock = socket.create_server((host, port), family=_family(host))
        self.port = sock.getsockname()[1]
        self._loop = asyncio.new_event_loop()
        self._slots = asyncio.Semaphore(MAX_CLIENTS)
        up = threading.Event()

        def serve() -> None:
            asyncio.set_event_loop(self._loop)
            start = asyncio.start_server(self._client, sock=sock, limit=MAX_HEAD)
            self._server = self._loop.run_until_complete(start)
            up.set()
            self._loop.run_forever()

        self._thread = threading.Thread(target=serve, name="dias-view", daemon=True)
        self._thread.start()
        up.wait(10)

    def close(self) -> None:
        async def shut() -> None:
            self._server.close()
            for task in asyncio.all_tasks():
                if task is not asyncio.current_task():
                    task.cancel()

        if self._thread.is_alive():
            asyncio.run_coroutine_threadsafe(shut(), self._loop).result(timeout=5)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=5)

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if self._slots.locked():
            await _respond(writer, 503, "text/plain", b"too many viewers\n")
            return
        async with self._slots:
            try:
                head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), HEAD_TIMEOUT_S)
            except asyncio.LimitOverrunError:
                await _respond(writer, 431, "text/plain", b"request head too large\n")
                return
            except (asyncio.IncompleteReadError, asyncio.TimeoutError, ConnectionError):
                writer.close()
                return
            lines = head.decode("latin-1").split("\r\n")
            method, _, rest = lines[0].partition(" ")
            path = rest.partition(" ")[0]
            headers = {
                k.strip().lower(): v.strip().lower()
                for k, _, v in (x.partition(":") for x in lines[1:])
            }
            if "websocket" in headers.get("upgrade", ""):
                offered = {x.strip() for x in headers.get("sec-websocket-protocol", "").split(",")}
                legacy = SDK not in offered and LEGACY in offered
                await self._relay(
                    _with_subprotocol(head, SDK) if legacy else head, reader, writer, legacy
                )
            elif method in ("GET", "HEAD") and path.partition("?")[0] in ("/", "/index.html"):
                body = self._page if method == "GET" else b""
                await _respond(writer, 200, "text/html; charset=utf-8", body, len(self._page))
            else:
                await _respond(writer, 404, "text/plain", b"not found: the page is at /\n")

    async def _relay(
        self,
        head: bytes,
        reader: asyncio.StreamReader,
        writer: asyncio.StreamWriter,
        legacy: bool,
    ) -> None:
        """Pass the connection through; for a ``legacy`` client, the server's answer names
        the subprotocol the client asked for (the two differ in name only)."""
        try:
            up_reader, up_writer = await asyncio.open_connection(
                "127.0.0.1", self.inner, limit=MAX_HEAD
            )
        except OSError:
            await _respond(writer, 502, "text/plain", b"the Foxglove server is gone\n")
            return
        up_writer.write(head)
        if legacy:
            try:
                answer = await asyncio.wait_for(up_reader.readuntil(b"\r\n\r\n"), HEAD_TIMEOUT_S)
            except (asyncio.IncompleteReadError, asyncio.TimeoutError, asyncio.LimitOverrunError):
                up_writer.close()
                writer.close()
                return
            writer.write(_with_subprotocol(answer, LEGACY))
        await asyncio.gather(_pipe(reader, up_writer), _pipe(up_reader, writer))


def _with_subprotocol(head: bytes, name: str) -> bytes:
    """An HTTP head whose Sec-WebSocket-Protocol header names ``name`` alone."""
    lines = head.split(b"\r\n")
    for i, line in enumerate(lines):
        if line.lower().startswith(b"sec-websocket-protocol:"):
            lines[i] = b"Sec-WebSocket-Protocol: " + name.encode()
    return b"\r\n".join(lines)


def _family(host: str) -> socket.AddressFamily:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


async def _pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    """Copy until either side closes; ``drain`` bounds what waits in our buffer."""
    try:
        while data := await reader.read(64 * 1024):
            writer.write(data)
            await writer.drain()
    except (ConnectionError, asyncio.CancelledError):
        pass
    finally:
        writer.close()


async def _respond(
    writer: asyncio.StreamWriter, status: int, ctype: str, body: bytes, length: int | None = None
) -> None:
    reason = {
        200: "OK",
        404: "Not Found",
        431: "Request Header Fields Too Large",
        502: "Bad Gateway",
        503: "Service Unavailable",
    }[status]
    head = (
        f"HTTP/1.1 {status} {reason}\r\nContent-Type: {ctype}\r\n"
        f"Content-Length: {len(body) if length is None else length}\r\n"
        "Cache-Control: no-store\r\nConnection: close\r\n\r\n"
    )
    with contextlib.suppress(ConnectionError):
        writer.write(head.encode() + body)
        await writer.drain()
    writer.close()
