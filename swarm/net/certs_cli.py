"""``dias-certs``: make the certificates of a secure run (swarm.net.pki).

``dias-certs DIR --robots N`` makes a fresh CA and a certificate for each of
robot-0 .. robot-N-1, the field and the supervisor (and router-<name> for each
of ``--routers``); ``--issue NAME`` adds one identity's certificate with the CA
already in DIR (a replacement robot, or a renewal).  ``--bundle HOST=ID,...``
then writes DIR/hosts/HOST/, all that host needs and no other host's key.
deploy/local.sh calls it for every run; for several machines, see
docs/security.md.
"""

from __future__ import annotations

import argparse
import datetime
import math
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path

from swarm import runfile
from swarm.cliutil import OneLineParser, UsageError, add_config_argument, option_value, run_tool
from swarm.net import pki

PROG = "dias-certs"
HOSTS_DIR = "hosts"


def _bundle(text: str) -> tuple[str, list[str]]:
    host, eq, ids = text.partition("=")
    if not (eq and host and ids):
        raise argparse.ArgumentTypeError(f"expected HOST=ID[,ID...], got {text!r:.80}")
    return host, ids.split(",")


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description="Make the certificates of a secure run: a CA and one Ed25519 key and "
        "certificate per identity (robot-<i>, field, supervisor, router-<name>), for the "
        "processes' --certs.",
        epilog="Give each machine only its own bundle, DIR/hosts/HOST (--bundle), and keep "
        "DIR itself, with ca.key and every key, off the robots (docs/security.md).",
    )
    p.add_argument("dir", type=Path, metavar="DIR", help="the folder to write")
    add_config_argument(p, "DIR (the file's certs), its routers and one --bundle per host")
    what = p.add_mutually_exclusive_group()
    what.add_argument(
        "--robots", type=int, metavar="N", help="a fresh CA and every identity of N robots"
    )
    what.add_argument(
        "--issue",
        action="append",
        metavar="NAME",
        help="one more identity (robot-<i>, field, supervisor or router-<name>) from the CA in "
        "DIR, or a renewed one; repeatable",
    )
    p.add_argument(
        "--routers",
        type=lambda text: text.split(","),
        default=[],
        metavar="NAME[,NAME...]",
        help="with --robots: a router-NAME identity for each NAME too (dias-router)",
    )
    p.add_argument(
        "--bundle",
        action="append",
        type=_bundle,
        default=[],
        metavar="HOST=ID[,ID...]",
        help="then write DIR/hosts/HOST/ for that host's --certs: ca.pem, every certificate "
        "(the roster) and the keys of these identities only; repeatable, each identity on one "
        "host at most; alone, bundles DIR as it is",
    )
    p.add_argument(
        "--days",
        type=float,
        default=7.0,
        metavar="D",
        help="validity in days (default 7, up to 3650). Short, because nothing checks "
        "revocation: a lost robot's key works until its certificate expires. For a deployment, "
        "give its length plus a margin, and renew before the end (docs/security.md)",
    )
    p.add_argument(
        "--host",
        action="append",
        metavar="IP|NAME",
        help="addresses to name in the certificates (default 127.0.0.1 and localhost); only "
        "informative, since peers are checked by name, not by address",
    )
    return p


def _span(seconds: float) -> str:
    days = round(seconds / 86400, 1)
    if days >= 1:
        return f"{days:g} day{'' if days == 1 else 's'}"
    return f"{round(seconds / 3600, 1):g} hours"


def _until(folder: Path, names: Iterable[str]) -> str:
    """Until when the certificates ``names`` work: the earliest end of theirs and the CA's
    (a certificate issued for longer than its CA has left ends with the CA)."""
    ends = [pki.validity(folder / f"{name}.pem")[1] for name in names]
    ca_end = pki.validity(folder / f"{pki.CA_NAME}.pem")[1]
    end = min(ca_end, *ends)
    when = f"{end:%Y-%m-%d %H:%M} UTC"
    left = (end - datetime.datetime.now(datetime.timezone.utc)).total_seconds()
    if left <= 0:
        return f"expired {when}"
    by_ca = ", the CA's end" if ca_end < max(ends) - datetime.timedelta(minutes=1) else ""
    return f"valid until {when} ({_span(left)}{by_ca})"


def make(args: argparse.Namespace) -> str:
    if not (math.isfinite(args.days) and 0 < args.days <= 3650):
        raise UsageError(f"--days must be in (0, 3650], got {args.days}")
    if args.robots is None and not args.issue and not args.bundle:
        raise UsageError("give --robots N, --issue NAME or --bundle HOST=ID")
    if args.routers and args.robots is None:
        raise UsageError("--routers goes with --robots (else --issue router-NAME)")
    hosts = args.host or ["127.0.0.1", "localhost"]
    pki.check_hosts(hosts)  # before anything is written
    bundles: dict[str, list[str]] = {}
    for host, ids in args.bundle:
        if host in bundles:
            raise UsageError(f"--bundle: host {host} given twice")
        bundles[host] = ids
    out = args.dir / HOSTS_DIR
    if args.robots is not None:
        if not 1 <= args.robots <= 1000:
            raise UsageError(f"--robots must be in 1..1000, got {args.robots}")
        if (args.dir / f"{pki.CA_NAME}.pem").exists():
            raise UsageError(f"{args.dir} already has a CA; use --issue, or a new folder")
        coming = pki.run_identities(args.robots) + [pki.router_identity(r) for r in args.routers]
        pki.check_bundles(bundles, coming, out)
        names = pki.make_run(args.dir, args.robots, hosts, args.days, args.routers)
    else:
        names = [pki.check_identity(n) for n in args.issue or []]
        if bundles:
            pki.check_bundles(bundles, {*pki.keyed(args.dir), *names}, out)
        for name in names:
            pki.issue(args.dir, name, hosts, args.days)
    said = []
    if names:
        said.append(f"wrote certificates for {', '.join(names)} to {args.dir}")
    if bundles:
        pki.write_bundles(args.dir, out, bundles)
        said.append(f"wrote bundles for {', '.join(bundles)} to {out}")
        names = pki.roster(args.dir)
    return f"{'; '.join(said)}; {_until(args.dir, names)}"


def _from_file(rf: runfile.RunFile, argv: list[str]) -> list[str]:
    """--config: the file's certs folder, its routers, and one bundle per host of the file
    with the identities of the processes the file places there (--robots N: the team)."""
    text = option_value(argv, "--robots")
    if text is None or not text.isdigit() or "certs" not in rf.data:
        raise runfile.RunFileError(
            f"with --config, give --robots N, and the file needs certs = DIR ({rf.path})"
        )
    local = runfile.Entry(runfile.LOCAL_HOST)
    hosts: dict[str, list[str]] = defaultdict(list)
    hosts[(rf.field() or local).host].append(pki.FIELD_IDENTITY)
    hosts[(rf.recorder() or local).host].append(pki.SUPERVISOR_IDENTITY)
    for name, entry in rf.routers().items():
        hosts[entry.host].append(pki.router_identity(name))
    for i in range(min(int(text), 10_000)):
        hosts[rf.robot(i).host].append(pki.robot_identity(i))
    routers = ["--routers", ",".join(rf.routers())] if rf.routers() else []
    bundles = [f"--bundle={h}={','.join(ids)}" for h, ids in hosts.items()]
    return [str(rf.resolve(rf.data["certs"])), *routers, *bundles]


def main(argv: list[str] | None = None) -> int:
    return run_tool(
        PROG,
        build_parser(),
        argv,
        make,
        bad_input=(pki.CertificateError, OSError),
        config=_from_file,
    )


if __name__ == "__main__":
    raise SystemExit(main())
