"""A gate in front of a TLS listener: connections that start no TLS handshake never reach it.

Zenoh's TLS listener (zenoh 1.10.2, zenoh-link-tls ``accept_task``) sleeps 100 ms after
every failed handshake, a constant fixed when the library is built
(``TLS_ACCEPT_THROTTLE_TIME``; upstream issue eclipse-zenoh/zenoh#2685).  So a burst of
TCP connections that close at once (3 700 in 5 s from one machine) was cleared at 10 a
second, and for six minutes no robot could join the field.  No setting of the session
changes it.

The gate owns the address the user names and passes a connection through, byte for byte,
to the listener on a loopback port, but only once the client has sent a whole TLS record
of the handshake (the ClientHello) within :data:`HELLO_S`.  A connection that sends
nothing, or something else, is closed here, unseen by Zenoh; TLS (and so the certificate
names the access rules check) still ends in Zenoh.  A source address may open at most
:data:`PER_ADDRESS` connections at once.  It runs its own event loop on a thread.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import threading
from collections import Counter

from swarm.ports import free_port

HELLO_S = 5.0
"""How long a client has to send its ClientHello."""
PER_ADDRESS = 64
"""Connections at once from one source address (a robot holds one or two)."""
MAX_RECORD = 2**14 + 2048
"""The largest TLS record (RFC 8446, 5.2)."""


def gated(endpoints: list[str]) -> tuple[list[str], list[Gate]]:
    """Zenoh listen endpoints with a :class:`Gate` in front of each ``tls/HOST:PORT``: the
    gate takes the address, Zenoh listens on a free loopback port behind it (an endpoint
    with options after ``#`` is left as it is).  Raises OSError if an address is taken."""
    out: list[str] = []
    gates: list[Gate] = []
    try:
        for endpoint in endpoints:
            scheme, _, address = endpoint.partition("/")
            host, _, port = address.rpartition(":")
            if scheme != "tls" or "#" in address or not port.isdigit():
                out.append(endpoint)
                continue
            inner = free_port()
            gates.append(Gate(host.strip("[]"), int(port), inner))
            out.append(f"tls/127.0.0.1:{inner}")
    except OSError:
        for g in gates:
            g.close()
        raise
    return out, gates


class Gate:
    """``host:port`` in front of the listener at 127.0.0.1:``inner``."""

    def __init__(self, host: str, port: int, inner: int) -> None:
        self.inner = inner
        self.refused = 0  # connections closed here: no handshake, or too many at once
        self.passed = 0
        self._open: Counter[str] = Counter()
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        sock = socket.create_server((host, port), family=family)  # the caller's error at once
        self.port = sock.getsockname()[1]
        self._loop = asyncio.new_event_loop()
        up = threading.Event()

        def serve() -> None:
            asyncio.set_event_loop(self._loop)
            self._server = self._loop.run_until_complete(
                asyncio.start_server(self._client, sock=sock)
            )
            up.set()
            self._loop.run_forever()

        self._thread = threading.Thread(target=serve, name="dias-gate", daemon=True)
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
        peer = writer.get_extra_info("peername")
        address = str(peer[0]) if isinstance(peer, tuple) else ""
        if self._open[address] >= PER_ADDRESS:
            self.refused += 1
            writer.close()
            return
        self._open[address] += 1
        try:
            hello = await _client_hello(reader)
            if hello is None:
                self.refused += 1
                writer.close()
                return
            try:
                up_reader, up_writer = await asyncio.open_connection("127.0.0.1", self.inner)
            except OSError:
                writer.close()
                return
            self.passed += 1
            up_writer.write(hello)
            await asyncio.gather(pipe(reader, up_writer), pipe(up_reader, writer))
        finally:
            self._open[address] -= 1
            if not self._open[address]:
                del self._open[address]


async def _client_hello(reader: asyncio.StreamReader) -> bytes | None:
    """The client's first TLS record if it is a whole handshake record sent within
    :data:`HELLO_S`, else None."""
    try:
        head = await asyncio.wait_for(reader.readexactly(5), HELLO_S)
        length = int.from_bytes(head[3:5], "big")
        if head[0] != 0x16 or head[1] != 0x03 or not 0 < length <= MAX_RECORD:
            return None  # not a TLS handshake record
        body = await asyncio.wait_for(reader.readexactly(length), HELLO_S)
    except (asyncio.IncompleteReadError, asyncio.TimeoutError, ConnectionError):
        return None
    return head + body


async def pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    """Copy until either side closes; ``drain`` bounds what waits in our buffer."""
    try:
        while data := await reader.read(64 * 1024):
            writer.write(data)
            await writer.drain()
    except (ConnectionError, asyncio.CancelledError):
        pass
    finally:
        with contextlib.suppress(Exception):
            writer.close()
