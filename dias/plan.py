"""What runs where: the processes a run file places on a host, in the order they start
(dias-launch starts them, ``--systemd`` writes their units)."""

from __future__ import annotations

import subprocess
import threading
from dataclasses import dataclass, field
from pathlib import Path

from fieldsim.cli_args import add_scenario_arguments, load_scenario
from swarm import runfile
from swarm.cliutil import OneLineParser, UsageError
from swarm.ports import free_port


@dataclass
class Proc:
    """One process this launcher starts."""

    name: str  # "robot-2", "field", "recorder", "router-base": also its log's name
    argv: list[str]
    host: str = runfile.LOCAL_HOST
    prefix: list[str] = field(default_factory=list)  # [hosts.<host>] prefix, on one machine
    popen: subprocess.Popen | None = None
    log: Path | None = None
    copies: list[threading.Thread] = field(default_factory=list)


def robot_count(rf: runfile.RunFile) -> int:
    """The scenario's team size, read as every process reads it."""
    parser = OneLineParser(prog="dias-launch", add_help=False)
    add_scenario_arguments(parser)
    try:
        args = parser.parse_args(rf.section_tokens("scenario"))
    except SystemExit:
        raise UsageError(
            f"{rf.path}: bad [scenario] (dias-sim --config {rf.path} says why)"
        ) from None
    return load_scenario(args).n_robots


def plan(rf: runfile.RunFile, host: str | None, n: int) -> list[Proc]:
    """The processes of ``host`` (every one if None), in the order they start."""
    cfg = str(rf.path.resolve())

    def mine(e: runfile.Entry | None) -> bool:
        return e is not None and (host is None or e.host == host)

    extra = set(rf.robot_ids()) - set(range(n))
    if extra:
        raise UsageError(f"{rf.path}: [[robot]] id {min(extra)}: the scenario has {n} robots")
    local = runfile.Entry(runfile.LOCAL_HOST)
    every = [
        (f"router-{name}", e, ["dias-router", "--name", name]) for name, e in rf.routers().items()
    ]
    every += [("field", rf.field() or local, ["dias-fieldsim"])]
    every += [("recorder", rf.recorder() or local, ["dias-recorder"])]
    every += [(f"robot-{i}", rf.robot(i), ["dias-agent", "--id", str(i)]) for i in range(n)]
    return [
        Proc(
            name,
            [argv[0], "--config", cfg, *argv[1:]],
            e.host,
            rf.prefix(e.host) if host is None else [],
        )
        for name, e, argv in every
        if mine(e)
    ]


def local_endpoints(rf: runfile.RunFile, procs: list[Proc], secure: bool) -> None:
    """A file that names no endpoints (one machine): the field listens on a free loopback
    port, every robot on one of its own, and everyone connects to the field."""
    if rf.names_endpoints():
        return
    scheme = "tls" if secure else "tcp"
    seed = f"{scheme}/127.0.0.1:{free_port()}"
    for p in procs:
        if p.name == "field":
            p.argv += ["--listen", seed]
        elif p.name == "recorder":
            p.argv += ["--connect", seed]
        elif p.name.startswith("robot-"):
            p.argv += ["--listen", f"{scheme}/127.0.0.1:{free_port()}", "--connect", seed]
