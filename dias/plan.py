"""What runs where: the processes a run file places on a host, in the order they start
(dias-launch starts them, ``--systemd`` writes their units)."""

from __future__ import annotations

import subprocess
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

from agent.schedule import ticks_per_iteration
from fieldsim.cli_args import add_scenario_arguments, load_scenario
from fieldsim.service import MAX_LEAD
from swarm import runfile
from swarm.cliutil import OneLineParser, UsageError
from swarm.ports import free_port


@dataclass
class Proc:
    """One process a launcher starts."""

    kind: str  # router, field, recorder, ros2-robot, agent
    name: str  # its log's name: router-base, field, recorder, ros2-robot-2, agent-2
    argv: list[str]
    host: str = runfile.LOCAL_HOST
    prefix: list[str] = field(default_factory=list)  # [hosts.<host>] prefix, on one machine
    robot: int | None = None
    popen: subprocess.Popen | None = None
    log: Path | None = None
    copies: list[threading.Thread] = field(default_factory=list)

    @property
    def label(self) -> str:
        """How messages name it: robot 2, the field, router base."""
        if self.kind == "agent":
            return f"robot {self.robot}"
        return self.name.replace("-", " ", 1) if self.kind != "field" else "the field"


def robot_count(rf: runfile.RunFile) -> int:
    """The scenario's team size, read as every process reads it."""
    parser = _ScenarioParser(prog=f"{rf.path}: [scenario]", add_help=False)
    add_scenario_arguments(parser)
    return load_scenario(parser.parse_args(rf.section_tokens("scenario"))).n_robots


class _ScenarioParser(OneLineParser):
    """Its error is the launcher's one line (a UsageError), not a second one of its own."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")


def plan(rf: runfile.RunFile, host: str | None, n: int) -> list[Proc]:
    """The processes of ``host`` (every one if None), in the order they start."""
    cfg = str(rf.path.resolve())

    extra = set(rf.robot_ids()) - set(range(n))
    if extra:
        raise UsageError(f"{rf.path}: [[robot]] id {min(extra)}: the scenario has {n} robots")
    local = runfile.Entry(runfile.LOCAL_HOST)
    named = ["--run", rf.run or "", "--config", cfg]  # --run first: pgrep finds them by it
    every = [
        Proc("router", f"router-{name}", ["dias-router", "--name", name, *named], e.host)
        for name, e in rf.routers().items()
    ]
    ticks = ticks_per_iteration(rf.data.get("algorithm", {}).get("sync", "lockstep"))
    lead = [] if ticks == 1 else ["--max-lead", str(MAX_LEAD * ticks)]  # the field too
    field_host = (rf.field() or local).host
    every += [Proc("field", "field", ["dias-fieldsim", *named, *lead], field_host)]
    every += [
        Proc("recorder", "recorder", ["dias-recorder", *named], (rf.recorder() or local).host)
    ]
    for i in rf.ros2_robot_ids():
        if not 0 <= i < n:
            raise UsageError(f"{rf.path}: [[ros2_robot]] id {i}: the scenario has {n} robots")
        argv = ["dias-ros2-robot", "--id", str(i), *named]
        every.append(Proc("ros2-robot", f"ros2-robot-{i}", argv, rf.ros2_robot(i).host, robot=i))
    for i in range(n):
        argv = ["dias-agent", "--id", str(i), *named]
        every.append(Proc("agent", f"agent-{i}", argv, rf.robot(i).host, robot=i))
    for p in every:
        p.prefix = rf.prefix(p.host) if host is None else []
    return [p for p in every if host is None or p.host == host]


def local_endpoints(rf: runfile.RunFile, procs: list[Proc], secure: bool) -> None:
    """A file that names no endpoints (one machine): the field listens on a free loopback
    port, every robot on one of its own, and everyone connects to the field."""
    if rf.names_endpoints():
        return
    scheme = "tls" if secure else "tcp"
    seed = f"{scheme}/127.0.0.1:{free_port()}"
    for p in procs:
        if p.kind == "field":
            p.argv += ["--listen", seed]
        elif p.kind == "recorder":
            p.argv += ["--connect", seed]
        elif p.kind == "agent":
            p.argv += ["--listen", f"{scheme}/127.0.0.1:{free_port()}", "--connect", seed]
