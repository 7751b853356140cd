"""The view's front door: the port the user names, serving the page and relaying
WebSocket upgrades to the SDK's server on a loopback port inside (dias.view.live).

The view shows the true field, so the front decides who may use it: the Host a request
names (against DNS rebinding), the Origin of a browser's page (against a foreign page in
the operator's own browser), how many connect at once and from one address, how long a
request head may take, and a slot kept for the operator.  It runs its own event loop on
a thread, and relays with bounded buffers, so a stuck browser backs up into the SDK's
queue, never into the process that logs.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import secrets
import socket
import threading
from collections import Counter
from collections.abc import Iterable
from importlib import resources

from swarm.net.gate import pipe

MAX_CLIENTS = 16
"""Viewers at once, besides the operator's reserved slot."""
MAX_PER_ADDRESS = 8
"""Connections at once from one address (the page and its WebSocket are two)."""
MAX_HEADS = 64
"""Connections at once still sending their request head (each for HEAD_TIMEOUT_S at most)."""
MAX_HEAD = 16 * 1024
"""Largest request head the front reads; a larger one gets 431 and is closed."""
HEAD_TIMEOUT_S = 10.0
SDK, LEGACY = "foxglove.sdk.v1", "foxglove.websocket.v1"
"""The SDK's server speaks only the first; clients of the protocol's older name (older
Lichtblick releases, PlotJuggler, clients written for foxglove_bridge 0.8) offer only the
second.  The two are one protocol under two names, so the front renames it in the
handshake, and such a client connects too."""


def page() -> bytes:
    """The static page, as shipped with the package."""
    return resources.files("dias.view").joinpath("page.html").read_bytes()


class Front:
    """``host:port``: the page on GET, WebSocket upgrades relayed to ``inner`` (loopback).

    The view shows the true field, so only its own page and the ``origins`` given may use
    it from a browser: a request whose Host is not localhost, an IP address or one of
    ``names`` (DNS rebinding), or whose Origin is another page's, gets 403.  At most
    :data:`MAX_CLIENTS` viewers and :data:`MAX_PER_ADDRESS` connections from one address
    are served at once; one more slot is kept for whoever holds :attr:`token` (the URLs
    the command prints), so that idle connections cannot lock the operator out."""

    def __init__(
        self,
        host: str,
        port: int,
        inner: int,
        names: Iterable[str] = (),
        origins: Iterable[str] = (),
    ) -> None:
        self.host, self.inner = host, inner
        self.names = {"localhost", *(n.lower() for n in names)}
        self.origins = {o.lower().rstrip("/") for o in origins}
        self.token = secrets.token_urlsafe(12)
        self._page = page()
        # bound here, in the caller's thread, so a taken port is the caller's error at once
        sock = socket.create_server((host, port), family=_family(host))
        self.port = sock.getsockname()[1]
        self.address = f"[{host}]:{self.port}" if ":" in host else f"{host}:{self.port}"
        self._loop = asyncio.new_event_loop()
        self._slots = asyncio.Semaphore(MAX_CLIENTS)
        self._operator = asyncio.Semaphore(1)
        self._heads = asyncio.Semaphore(MAX_HEADS)
        self._per_address: Counter[str] = Counter()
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

    def refusal(self, headers: dict[str, str]) -> str | None:
        """Why a request may not be served (Host, Origin), or None."""
        host = headers.get("host", "")
        name = host[1:].partition("]")[0] if host.startswith("[") else host.rpartition(":")[0]
        name = name if host.startswith("[") or host.rpartition(":")[2].isdigit() else host
        if not (_is_ip(name) or name in self.names):
            return f"host {host or '(none)'!r} is not one this view serves"
        origin = headers.get("origin")
        if origin is not None and origin.rstrip("/") not in {f"http://{host}", *self.origins}:
            return f"origin {origin!r} may not read this view (dias-view --view-origin)"
        return None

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
        peer = writer.get_extra_info("peername")
        address = str(peer[0]) if isinstance(peer, tuple) else ""
        if self._per_address[address] >= MAX_PER_ADDRESS or self._heads.locked():
            await _respond(writer, 503, "text/plain", b"too many connections\n")
            return
        self._per_address[address] += 1
        try:
            async with self._heads:
                head = await self._head(reader, writer)
            if head is not None:
                await self._serve(head, reader, writer)
        finally:
            self._per_address[address] -= 1
            if not self._per_address[address]:
                del self._per_address[address]

    async def _head(
        self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> bytes | None:
        try:
            return await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), HEAD_TIMEOUT_S)
        except asyncio.LimitOverrunError:
            await _respond(writer, 431, "text/plain", b"request head too large\n")
        except (asyncio.IncompleteReadError, asyncio.TimeoutError, ConnectionError):
            writer.close()
        return None

    async def _serve(
        self, head: bytes, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        lines = head.decode("latin-1").split("\r\n")
        method, _, rest = lines[0].partition(" ")
        path, _, query = rest.partition(" ")[0].partition("?")
        headers = {
            k.strip().lower(): v.strip().lower()
            for k, _, v in (x.partition(":") for x in lines[1:])
        }
        why = self.refusal(headers)
        if why is not None:
            await _respond(writer, 403, "text/plain", f"forbidden: {why}\n".encode())
            return
        operator = f"operator={self.token}" in query.split("&")
        slots = self._operator if operator and not self._operator.locked() else self._slots
        if slots.locked():
            await _respond(writer, 503, "text/plain", b"too many viewers\n")
            return
        async with slots:
            if "websocket" in headers.get("upgrade", ""):
                offered = {x.strip() for x in headers.get("sec-websocket-protocol", "").split(",")}
                legacy = SDK not in offered and LEGACY in offered
                await self._relay(
                    _with_subprotocol(head, SDK) if legacy else head, reader, writer, legacy
                )
            elif method in ("GET", "HEAD") and path in ("/", "/index.html"):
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
        await asyncio.gather(pipe(reader, up_writer), pipe(up_reader, writer))


def _with_subprotocol(head: bytes, name: str) -> bytes:
    """An HTTP head whose Sec-WebSocket-Protocol header names ``name`` alone."""
    lines = head.split(b"\r\n")
    for i, line in enumerate(lines):
        if line.lower().startswith(b"sec-websocket-protocol:"):
            lines[i] = b"Sec-WebSocket-Protocol: " + name.encode()
    return b"\r\n".join(lines)


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def _family(host: str) -> socket.AddressFamily:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


async def _respond(
    writer: asyncio.StreamWriter, status: int, ctype: str, body: bytes, length: int | None = None
) -> None:
    reason = {
        200: "OK",
        403: "Forbidden",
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
