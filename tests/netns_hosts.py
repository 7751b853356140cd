"""Hosts on separate networks, as network namespaces, for the multi-host tests.

Each host is a namespace with one veth link per network it is on, to a bridge of that
network in a hub namespace.  A host on network A has no route to network B, and no
namespace forwards IP, so two hosts reach each other only if they share a network (or
through a Zenoh router on both).  Needs root and ``ip netns``; :func:`why_not` says why a
machine cannot."""

from __future__ import annotations

import shutil
import subprocess
import uuid


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


def why_not() -> str | None:
    """Why this machine cannot make the hosts, or None."""
    if shutil.which("ip") is None:
        return "needs ip (iproute2)"
    try:
        with Hosts() as h:
            h.network("a", "10.99.0")
            h.host("x", a=1)
    except (subprocess.CalledProcessError, OSError) as e:
        err = getattr(e, "stderr", "") or str(e)
        return f"cannot make network namespaces and veth links here: {err.strip()}"
    return None


class Hosts:
    """``with Hosts() as h: h.network("a", "10.66.0"); h.host("r0", a=2)``: namespaces
    named ``<tag>-<host>``, removed on exit."""

    def __init__(self) -> None:
        self.tag = f"dn{uuid.uuid4().hex[:5]}"
        self.made: list[str] = []
        self.nets: dict[str, str] = {}
        self.links = 0

    def __enter__(self) -> Hosts:
        self._ns("hub")
        return self

    def __exit__(self, *exc: object) -> None:
        for ns in reversed(self.made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)

    def _ns(self, name: str) -> str:
        ns = f"{self.tag}-{name}"
        _ip("netns", "add", ns)
        self.made.append(ns)
        _ip("-n", ns, "link", "set", "lo", "up")
        return ns

    def network(self, name: str, prefix: str) -> None:
        """A /24 network ``prefix``.0/24 (a bridge in the hub)."""
        hub = f"{self.tag}-hub"
        _ip("-n", hub, "link", "add", f"br{name}", "type", "bridge")
        _ip("-n", hub, "link", "set", f"br{name}", "up")
        self.nets[name] = prefix

    def host(self, name: str, **addresses: int) -> str:
        """A host on the networks named, at ``prefix.<n>`` on each; returns its namespace."""
        ns = self._ns(name)
        hub = f"{self.tag}-hub"
        for net, n in addresses.items():
            self.links += 1
            outer, inner = f"{self.tag}v{self.links}", f"{self.tag}i{self.links}"
            _ip("link", "add", "dev", outer, "type", "veth", "peer", "name", inner)
            _ip("link", "set", outer, "netns", hub)
            _ip("link", "set", inner, "netns", ns)
            _ip("-n", hub, "link", "set", outer, "master", f"br{net}", "up")
            _ip("-n", ns, "addr", "add", f"{self.nets[net]}.{n}/24", "dev", inner)
            _ip("-n", ns, "link", "set", inner, "up")
        return ns

    def ns(self, host: str) -> str:
        return f"{self.tag}-{host}"

    def exec(self, host: str) -> list[str]:
        """The prefix that runs a command on ``host``."""
        return ["ip", "netns", "exec", self.ns(host)]

    def reaches(self, src: str, address: str, port: int) -> bool:
        """Whether ``src`` gets an answer (a refusal counts) from address:port over TCP."""
        code = (
            "import socket,sys\ns=socket.socket();s.settimeout(2)\n"
            f"try: s.connect(({address!r},{port}))\n"
            "except ConnectionRefusedError: sys.exit(0)\n"
            "except OSError: sys.exit(1)\n"
        )
        import sys

        done = subprocess.run([*self.exec(src), sys.executable, "-c", code], capture_output=True)
        return done.returncode == 0
