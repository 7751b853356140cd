"""``dias-router``: a Zenoh router for robots that cannot reach each other.

Robots on two networks with no route between them, or behind NAT, or on a radio
link to a base station, meet at a router both can reach: each is a client of it
(``--mode client --connect`` the router), or each network has its own router and
the routers are linked (one ``--connect``\\ s to the other), as rmw_zenoh joins
hosts.  Measured in network namespaces (docs/runtime.md): clients of one router,
and clients of two linked routers, see every token and every sample; *peers*
attached to one router that cannot reach each other see neither.

It has the same security as every process of a run: mutual TLS as
``router-<name>`` and the run's access rules, which it applies to each identity
where that identity connects to it (swarm.net.zsecurity).  A gate keeps
connections that start no TLS handshake from Zenoh's listener (swarm.net.gate).
It stops by itself once the run's robots have gone (``--grace``), or on a signal.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys

from swarm import runfile
from swarm.cliutil import OneLineParser, UsageError, add_config_argument, option_value, run_tool
from swarm.net import pki
from swarm.net.gate import gated_listen
from swarm.net.lifetime import RunEnd, add_lifetime_arguments, watch_robots
from swarm.net.zsession import (
    ZenohSetupError,
    add_zenoh_arguments,
    close_session,
    config_from_args,
    open_session,
    warn_if_insecure,
)
from swarm.wire import keys

PROG = "dias-router"


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description="Route a run's messages between robots that cannot reach each other: "
        "they connect to it as clients (--mode client), or to one router per network with "
        "the routers linked (--connect the other router).",
        epilog="example: dias-router --name base --run demo --certs certs "
        "--listen tls/10.66.0.1:7447 --listen tls/10.67.0.1:7447",
    )
    p.add_argument(
        "--name",
        required=True,
        metavar="NAME",
        help="this router's name: its identity is router-NAME (a certificate of that name, "
        "dias-certs --routers NAME), and a run file's [[router]] of that name",
    )
    add_config_argument(p, "the run and this router's network options")
    add_zenoh_arguments(p, mode=False)
    add_lifetime_arguments(p, "exit")
    p.add_argument("--quiet", action="store_true", help="no log lines on stderr")
    return p


def _from_file(rf: runfile.RunFile, argv: list[str]) -> list[str]:
    name = option_value(argv, "--name")
    if name is None:
        raise runfile.RunFileError("with --config, --name NAME says which router of the file")
    return rf.for_router(name)


async def route(args: argparse.Namespace) -> int:
    identity = pki.router_identity(args.name)  # CertificateError names what is wrong
    keys.check_run_name(args.run)
    if not args.listen and not args.connect:
        raise UsageError("a router needs --listen (where clients connect) or --connect")
    with gated_listen(args.listen) as (listen, gates):
        cfg = config_from_args(
            argparse.Namespace(**{**vars(args), "listen": listen}), identity, mode="router"
        )
        loop = asyncio.get_running_loop()
        stop = asyncio.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        session = await asyncio.to_thread(open_session, cfg)
        warn_if_insecure(args, identity)
        end = RunEnd(stop, args.grace, args.stay)
        try:
            watcher = watch_robots(session, args.run, end.robot)
            if not args.quiet:
                where = ", ".join([*args.listen, *(f"to {c}" for c in args.connect)])
                print(f"{PROG} {args.name}: routing run {args.run} ({where})", file=sys.stderr)
            await stop.wait()
            watcher.undeclare()
        finally:
            await close_session(session)
    if not args.quiet:
        refused = sum(g.refused for g in gates)
        print(
            f"{PROG} {args.name}: stopped; saw {len(end.seen_robots)} robots; its gate closed "
            f"{refused} connections that started no TLS handshake",
            file=sys.stderr,
        )
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_tool(
        PROG,
        build_parser(),
        argv,
        lambda args: asyncio.run(route(args)),
        bad_input=(ZenohSetupError, ValueError),
        config=_from_file,
    )


if __name__ == "__main__":
    raise SystemExit(main())
