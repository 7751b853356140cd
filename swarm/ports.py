"""Free loopback ports, for launchers, tests and benchmarks that start servers on them.

    python -m swarm.ports 4      # four distinct free ports on one line (deploy/local.sh)

The ports are bound together and then released, so they are distinct; another process may
still take one before its user binds it, which on a test machine does not happen in
practice.
"""

from __future__ import annotations

import socket
import sys


def free_ports(n: int, host: str = "127.0.0.1") -> list[int]:
    """``n`` distinct ports that were free on ``host`` a moment ago."""
    socks = [socket.socket() for _ in range(n)]
    try:
        for s in socks:
            s.bind((host, 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def free_port(host: str = "127.0.0.1") -> int:
    """One port that was free on ``host`` a moment ago."""
    return free_ports(1, host)[0]


if __name__ == "__main__":
    print(" ".join(map(str, free_ports(int(sys.argv[1])))))
