"""``dias-certs``: make the certificates of a secure run (swarm.net.pki).

``dias-certs DIR --robots N`` makes a fresh CA and a certificate for each of
robot-0 .. robot-N-1, the field and the supervisor; ``--issue NAME`` adds one
identity's certificate with the CA already in DIR (a replacement robot, say).
deploy/local.sh calls it for every run; for several machines, see
docs/security.md.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from swarm.cliutil import OneLineParser, UsageError, run_tool
from swarm.net import pki

PROG = "dias-certs"


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description="Make the certificates of a secure run: a CA and one Ed25519 key and "
        "certificate per identity (robot-<i>, field, supervisor), for the processes' --certs.",
        epilog="Copy DIR to every machine of the run, but give each machine only its own "
        "identity's .key file and keep ca.key off the robots (docs/security.md).",
    )
    p.add_argument("dir", type=Path, metavar="DIR", help="the folder to write")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--robots", type=int, metavar="N", help="a fresh CA and every identity of N robots"
    )
    what.add_argument(
        "--issue",
        action="append",
        metavar="NAME",
        help="one more identity (robot-<i>, field or supervisor) from the CA in DIR; repeatable",
    )
    p.add_argument(
        "--days", type=float, default=7.0, metavar="D", help="validity in days (default 7)"
    )
    p.add_argument(
        "--host",
        action="append",
        metavar="IP|NAME",
        help="addresses to name in the certificates (default 127.0.0.1 and localhost); only "
        "informative, since peers are checked by name, not by address",
    )
    return p


def make(args: argparse.Namespace) -> str:
    if not (math.isfinite(args.days) and 0 < args.days <= 3650):
        raise UsageError(f"--days must be in (0, 3650], got {args.days}")
    hosts = args.host or ["127.0.0.1", "localhost"]
    pki.check_hosts(hosts)  # before anything is written
    if args.robots is not None:
        if not 1 <= args.robots <= 1000:
            raise UsageError(f"--robots must be in 1..1000, got {args.robots}")
        if (args.dir / f"{pki.CA_NAME}.pem").exists():
            raise UsageError(f"{args.dir} already has a CA; use --issue, or a new folder")
        names = pki.make_run(args.dir, args.robots, hosts, args.days)
    else:
        names = [pki.check_identity(n) for n in args.issue]
        for name in names:
            pki.issue(args.dir, name, hosts, args.days)
    return f"wrote certificates for {', '.join(names)} to {args.dir}"


def main(argv: list[str] | None = None) -> int:
    return run_tool(PROG, build_parser(), argv, make, bad_input=(pki.CertificateError, OSError))


if __name__ == "__main__":
    raise SystemExit(main())
