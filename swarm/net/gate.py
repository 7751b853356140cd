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
:data:`PER_ADDRESS` connections at once.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import threading
from collections import Counter
from collections.abc import Iterator

from swarm.cliutil import UsageError
from swarm.ports import free_port

HELLO_S = 5.0
"""How long a client has to send its ClientHello."""
PER_ADDRESS = 64
"""Connections at once from one source address (a robot holds one or two)."""
MAX_WAITING = 256
"""Connections at once still to send their ClientHello (each for HELLO_S at most)."""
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


@contextlib.contextmanager
def gated_listen(endpoints: list[str]) -> Iterator[tuple[list[str], list[Gate]]]:
    """:func:`gated` for a process that listens where others join (the field, a router):
    an address taken is bad input (UsageError, one line); the gates close at the end."""
    try:
        listen, gates = gated(endpoints)
    except OSError as e:
        raise UsageError(f"--listen {' '.join(endpoints)}: {e.strerror or e}") from None
    try:
        yield listen, gates
    finally:
        for g in gates:
            g.close()


class Gate:
    """``host:port`` in front of the listener at 127.0.0.1:``inner``.

    One thread accepts; each connection gets a thread that waits for its ClientHello
    (at most :data:`MAX_WAITING` at once, so that silent connections cost a bounded number
    of threads) and then relays one way while a second relays the other.  Blocking
    sockets in threads: an asyncio relay was measured to stall a Zenoh query 40 ms in
    one of ten (0.7 ms median, 44 ms p90, against 0.3 and 0.35 with threads)."""

    def __init__(self, host: str, port: int, inner: int) -> None:
        self.inner = inner
        self.refused = 0  # connections closed here: no handshake, or too many at once
        self.passed = 0
        self._open: Counter[str] = Counter()
        self._waiting = 0
        self._lock = threading.Lock()
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._sock = socket.create_server((host, port), family=family)  # taken: OSError now
        self.port = self._sock.getsockname()[1]
        self._closed = False
        self._thread = threading.Thread(target=self._accept, name="dias-gate", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._closed = True
        with contextlib.suppress(OSError):
            self._sock.shutdown(socket.SHUT_RDWR)
        self._sock.close()
        self._thread.join(timeout=5)

    def _accept(self) -> None:
        while not self._closed:
            try:
                conn, peer = self._sock.accept()
            except OSError:
                return
            address = str(peer[0])
            with self._lock:
                full = self._open[address] >= PER_ADDRESS or self._waiting >= MAX_WAITING
                if not full:
                    self._open[address] += 1
                    self._waiting += 1
            if full:
                self._refuse(conn)
                continue
            threading.Thread(target=self._client, args=(conn, address), daemon=True).start()

    def _refuse(self, conn: socket.socket) -> None:
        with self._lock:
            self.refused += 1
        conn.close()

    def _client(self, conn: socket.socket, address: str) -> None:
        try:
            hello = _client_hello(conn)
            with self._lock:
                self._waiting -= 1
            if hello is None:
                self._refuse(conn)
                return
            try:
                up = socket.create_connection(("127.0.0.1", self.inner), timeout=HELLO_S)
            except OSError:
                conn.close()
                return
            with self._lock:
                self.passed += 1
            for s in (conn, up):
                s.settimeout(None)
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            up.sendall(hello)
            back = threading.Thread(target=relay, args=(up, conn), daemon=True)
            back.start()
            relay(conn, up)
            back.join()
            up.close()
            conn.close()
        finally:
            with self._lock:
                self._open[address] -= 1
                if not self._open[address]:
                    del self._open[address]


def _client_hello(conn: socket.socket) -> bytes | None:
    """The client's first TLS record if it is a whole handshake record sent within
    :data:`HELLO_S`, else None."""
    conn.settimeout(HELLO_S)
    try:
        head = _exactly(conn, 5)
        length = int.from_bytes(head[3:5], "big") if head else 0
        if head is None or head[0] != 0x16 or head[1] != 0x03 or not 0 < length <= MAX_RECORD:
            return None  # not a TLS handshake record
        body = _exactly(conn, length)
    except OSError:  # a timeout too
        return None
    return None if body is None else head + body


def _exactly(conn: socket.socket, n: int) -> bytes | None:
    data = b""
    while len(data) < n:
        chunk = conn.recv(n - len(data))
        if not chunk:
            return None
        data += chunk
    return data


def relay(src: socket.socket, dst: socket.socket) -> None:
    """Copy ``src`` to ``dst`` until ``src`` is done, then pass its end on (a half close:
    what ``dst`` still sends back keeps flowing the other way)."""
    try:
        while data := src.recv(64 * 1024):
            dst.sendall(data)
    except OSError:
        pass
    finally:
        with contextlib.suppress(OSError):
            dst.shutdown(socket.SHUT_WR)


async def pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    """Copy until either side closes; ``drain`` bounds what waits in our buffer (the view's
    front, which serves a browser, not a robot's link)."""
    try:
        while data := await reader.read(64 * 1024):
            writer.write(data)
            await writer.drain()
    except (ConnectionError, asyncio.CancelledError):
        pass
    finally:
        with contextlib.suppress(Exception):
            writer.close()
