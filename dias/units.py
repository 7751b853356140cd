"""``dias-launch FILE --systemd DIR``: one systemd unit per process of a run file.

Each unit runs what dias-launch would (``dias-<command> --config FILE ...``), so a host's
processes can start at boot and be restarted by systemd instead of by a launcher.  Per host
``DIR/<host>/``: ``dias-<run>-<process>.service`` and ``dias-<run>.target``, which wants
them all (``systemctl start dias-<run>.target``).  A robot's unit orders itself after the
host's field and routers, if any, so they are there when it starts; the run still tolerates
any order (robots wait for the field, --start-timeout).  Scoring stays a separate step:
``dias-report OUT/run.mcap`` where the recorder ran.
"""

from __future__ import annotations

import shlex
from collections import defaultdict
from pathlib import Path

from swarm import runfile
from swarm.cliutil import UsageError, write_new

HELPERS = ("router-", "field")


def unit_text(
    rf: runfile.RunFile, name: str, argv: list[str], bin_dir: Path, after: list[str]
) -> str:
    command = " ".join(shlex.quote(a) for a in [str(bin_dir / argv[0]), *argv[1:]])
    order = " ".join(["network-online.target", *after])
    return (
        "[Unit]\n"
        f"Description=dias run {rf.run}: {name}\n"
        f"Wants=network-online.target\nAfter={order}\n"
        f"PartOf=dias-{rf.run}.target\n\n"
        "[Service]\nType=simple\n"
        f"ExecStart={command}\n"
        # a run ends when its robots finish: a unit that exits 0 is done, not restarted
        "Restart=on-failure\nRestartSec=2\n"
        "KillSignal=SIGTERM\nTimeoutStopSec=10\n\n"
        f"[Install]\nWantedBy=dias-{rf.run}.target\n"
    )


def write_units(rf: runfile.RunFile, procs, out: Path, bin_dir: Path) -> str:
    """Write the units of ``procs`` (dias.launch.plan); returns the summary line."""
    if not rf.names_endpoints():
        raise UsageError(f"--systemd: {rf.path} names no endpoints (listen, connect)")
    if not rf.insecure and all(rf.certs(p.host) is None for p in procs):
        raise UsageError(f"--systemd: {rf.path} names no certs (or insecure = true)")
    by_host: dict[str, list] = defaultdict(list)
    for p in procs:
        by_host[p.host].append(p)
    written = 0
    for host, mine in by_host.items():
        folder = out / host
        folder.mkdir(parents=True, exist_ok=True)
        units = {p.name: f"dias-{rf.run}-{p.name}.service" for p in mine}
        helpers = [units[p.name] for p in mine if p.name.startswith(HELPERS)]
        for p in mine:
            after = helpers if p.name.startswith("robot-") else []
            text = unit_text(rf, p.name, p.argv, bin_dir, after)
            write_new(folder / units[p.name], text.encode())
            written += 1
        target = (
            f"[Unit]\nDescription=dias run {rf.run} on host {host}\n"
            f"Wants={' '.join(units.values())}\n\n[Install]\nWantedBy=multi-user.target\n"
        )
        write_new(folder / f"dias-{rf.run}.target", target.encode())
    return f"wrote {written} units for {len(by_host)} hosts to {out}"
