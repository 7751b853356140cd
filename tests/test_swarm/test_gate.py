"""swarm.net.gate: a connection reaches the listener behind the gate only once it has sent
a whole TLS handshake record, and then byte for byte."""

from __future__ import annotations

import contextlib
import socket
import threading
import time

from swarm.net.gate import Gate, gated
from swarm.ports import free_port

HELLO = bytes([0x16, 0x03, 0x01, 0x00, 0x05]) + b"hello"  # a handshake record of 5 bytes


def _echo_server() -> tuple[socket.socket, list[bytes]]:
    """A listener that records what each connection sent and echoes it."""
    server = socket.create_server(("127.0.0.1", 0))
    got: list[bytes] = []

    def serve() -> None:
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            with conn:
                data = b""
                while chunk := conn.recv(65536):  # until the client is done
                    data += chunk
                    conn.sendall(chunk)
                got.append(data)

    threading.Thread(target=serve, daemon=True).start()
    return server, got


def test_only_a_tls_handshake_is_passed_through() -> None:
    server, got = _echo_server()
    gate = Gate("127.0.0.1", free_port(), server.getsockname()[1])
    try:
        for junk in (b"", b"GET / HTTP/1.1\r\n\r\n", bytes([0x16, 0x03, 0x01, 0xFF, 0xFF])):
            with socket.create_connection(("127.0.0.1", gate.port), 5) as s:
                # the gate may close a refused connection at any moment, even before the
                # client is done (seen on a loaded machine: ENOTCONN at the shutdown)
                with contextlib.suppress(OSError):
                    s.sendall(junk)
                    s.shutdown(socket.SHUT_WR)
                with contextlib.suppress(ConnectionResetError):  # closed with bytes unread
                    assert s.recv(100) == b""  # closed by the gate
        with socket.create_connection(("127.0.0.1", gate.port), 5) as s:
            s.sendall(HELLO + b" and more")
            s.shutdown(socket.SHUT_WR)
            echoed = b""
            while chunk := s.recv(100):
                echoed += chunk
        assert echoed == HELLO + b" and more"
        deadline = time.monotonic() + 5
        while gate.refused < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        while not got and time.monotonic() < deadline:
            time.sleep(0.01)
        assert gate.refused == 3 and gate.passed == 1 and got == [HELLO + b" and more"]
    finally:
        gate.close()
        server.close()


def test_only_plain_tls_endpoints_get_a_gate() -> None:
    port = free_port()
    endpoints, gates = gated([f"tls/127.0.0.1:{port}", "tcp/127.0.0.1:1", "tls/h:1#x=1"])
    try:
        assert len(gates) == 1 and gates[0].port == port
        assert endpoints[0].startswith("tls/127.0.0.1:") and endpoints[0] != f"tls/127.0.0.1:{port}"
        assert endpoints[1:] == ["tcp/127.0.0.1:1", "tls/h:1#x=1"]
    finally:
        for g in gates:
            g.close()
