"""``dias-launch FILE``: start a run file's processes, wait for the run, score it.

On one machine (no ``--host``) it starts every process of the file; with ``--host NAME``
only that host's, so each machine of a run starts its own part from the same file.  Each
process is started as ``dias-<command> --config FILE`` plus its own id, so the file is the
one place its options live; a process started by hand or by systemd from the same file
(``--systemd DIR``) is the same process.

Order on a host: routers, the field, the recorder (until it is subscribed), the robots.
Every process started is stopped on success, failure, Ctrl-C or SIGTERM, and gets SIGTERM
if the launcher dies (Linux's parent-death signal); bad input is one line and exit 2
before anything starts; logs never follow a planted link.  The recorder's host scores the
recording (dias-report) into result.json, whoever was lost.

Exit status: 0 scored (or, on a host without the recorder, at least one of its robots
finished; a host with only helpers: they ended well), 1 the run failed (every robot lost,
the recording incomplete, a helper died), 2 bad input, 130/143 interrupted.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from dias.plan import Proc, local_endpoints, plan, robot_count
from fieldsim.scenario import ScenarioError
from swarm import runfile
from swarm.cliutil import (
    OneLineParser,
    RunFailed,
    UsageError,
    make_out_dir,
    option_value,
    run_tool,
    runs_dir,
)
from swarm.net import pki

PROG = "dias-launch"
STOP_S = 2.0  # after SIGTERM, before SIGKILL
RECORDER_READY_S = 15.0  # for the recorder to say it is subscribed
GRACE_S = 1.0
"""The helpers' --grace when the file names none: this launcher knows when its robots end."""
HELPERS_S = 10.0
"""After this host's robots ended, how long the helpers have to stop by themselves (they
do, --grace after the robots' tokens went) before they are stopped."""


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description="Start the processes of a run file (docs/runtime.md), on this machine "
        "(all of them) or as one host of the run (--host), wait for the run to end, and "
        "score it where the recorder runs.",
        epilog="examples: dias-launch deploy/local.toml | dias-launch run.toml --host base | "
        "dias-launch run.toml --systemd units/",
    )
    p.add_argument("file", type=Path, metavar="FILE", help="the run file (TOML)")
    p.add_argument(
        "--host",
        metavar="NAME",
        help="start only the processes the file places on host NAME (default: every "
        "process, on this machine)",
    )
    p.add_argument(
        "--out", type=Path, metavar="DIR", help="output folder (default: the file's out)"
    )
    p.add_argument(
        "--systemd",
        type=Path,
        metavar="DIR",
        help="write one systemd unit per process (DIR/<host>/dias-<run>-<process>.service, "
        "and a target per host) instead of starting anything",
    )
    p.add_argument("--quiet", action="store_true", help="no progress and no notes")
    p.add_argument("--no-figure", action="store_true", help="no run.png")
    return p


# -- running ------------------------------------------------------------------------------
try:  # looked up here, not in the child between fork and exec
    _PRCTL = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux: our own signal handlers must do
    _PRCTL = None
PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the launcher dies.  Every process is started
    before any thread of ours (the recorder's copier), so no lock is held at the fork."""
    if _PRCTL is not None:
        _PRCTL(PR_SET_PDEATHSIG, signal.SIGTERM)


def _open_log(path: Path):
    """A new log file, never through a link planted at ``path``."""
    path.unlink(missing_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    return os.fdopen(fd, "wb")


class Launcher:
    def __init__(self, bin_dir: Path, out: Path, quiet: bool, bar: bool = False) -> None:
        self.bin = bin_dir
        self.out = out
        self.quiet = quiet
        self.bar = bar  # the recorder draws its progress bar on our terminal
        self.started: list[Proc] = []

    def say(self, text: str) -> None:
        if not self.quiet:
            print(f"{PROG}: {text}", file=sys.stderr)

    def start(self, p: Proc) -> None:
        p.log = self.out / "logs" / f"{p.name}.log"
        stdout = subprocess.DEVNULL  # the recorder's progress: to our terminal, or copied
        if p.kind == "recorder":
            stdout = sys.stderr if self.bar else subprocess.PIPE
        with _open_log(p.log) as err:
            p.popen = subprocess.Popen(
                [*p.prefix, str(self.bin / p.argv[0]), *p.argv[1:]],
                stdout=stdout,
                stderr=err,
                stdin=subprocess.DEVNULL,
                preexec_fn=_die_with_parent,
            )
        self.started.append(p)

    def copy_output(self) -> None:
        """Once everything is started: the recorder's progress lines, to us and a file."""
        for p in self.started:
            if p.popen.stdout is not None:
                t = threading.Thread(target=self._copy, args=(p,), daemon=True)
                t.start()
                p.copies.append(t)

    def _copy(self, p: Proc) -> None:
        with _open_log(self.out / "logs" / "recorder.out") as keep:
            for line in p.popen.stdout:
                keep.write(line)
                keep.flush()
                if not self.quiet:
                    sys.stderr.write(line.decode("utf-8", "replace"))

    def await_ready(self, p: Proc, waits_for_viewer: bool = False) -> None:
        """Until the recorder's log says it is subscribed (no robot may talk before); with a
        live view as long as it waits for a viewer, after saying where the view is."""
        deadline = time.monotonic() + RECORDER_READY_S
        told = False
        while waits_for_viewer or time.monotonic() < deadline:
            text = p.log.read_text(errors="replace")
            if "recording" in text:
                return
            if p.popen.poll() is not None:
                raise RunFailed(f"the recorder exited: {_tail(p.log)}")
            if not told and "live view at" in text:
                self.say(text[text.index("live view at") :].splitlines()[0])
                told = True
            time.sleep(0.1)
        raise RunFailed(f"the recorder did not subscribe within {RECORDER_READY_S:g} s")

    def stop_all(self) -> None:
        """SIGTERM to everything still running, SIGKILL to what is left after STOP_S."""
        for p in self.started:
            if p.popen.poll() is None:
                p.popen.terminate()
        deadline = time.monotonic() + STOP_S
        for p in self.started:
            try:
                p.popen.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.popen.kill()
                p.popen.wait()
        for p in self.started:
            for t in p.copies:
                t.join(1.0)


def _tail(path: Path) -> str:
    return ["", *path.read_text(errors="replace").strip().splitlines()][-1] or "(no output)"


def launch(args: argparse.Namespace) -> int | str:
    rf = runfile.load(args.file)
    if rf.run is None:
        raise UsageError(f'{args.file}: the run file needs a run name (run = "NAME")')
    n = robot_count(rf)
    if args.host is not None and args.host not in rf.hosts(n):
        raise UsageError(f"--host {args.host}: the file's hosts are {', '.join(rf.hosts(n))}")
    procs = plan(rf, args.host, n)
    if args.systemd is not None:
        from dias.units import write_units  # only this option needs it

        return write_units(rf, procs, args.systemd, _bin_dir())
    if not procs:
        raise UsageError(f"--host {args.host}: the file places no process there")
    bin_dir = _bin_dir()
    _check_robots(bin_dir, rf, procs)  # before anything is written or started
    out = make_out_dir(args.out or rf.out or runs_dir() / rf.run)
    if (out / "logs").is_symlink():
        raise UsageError(f"{out}/logs is a symbolic link: refusing to write the logs through it")
    (out / "logs").mkdir(exist_ok=True)
    own = {"recorder": ("run.mcap", "result.json", "run.png"), "field": ("field-memory.json",)}
    for name in {n for p in procs for n in own.get(p.kind, ())}:  # hosts may share a folder
        (out / name).unlink(missing_ok=True)
    secure = _certs(rf, args.host, n, out, procs)
    if args.host is None:
        local_endpoints(rf, procs, secure)
    grace = [] if "grace" in rf.data.get("swarm", {}) else ["--grace", f"{GRACE_S:g}"]
    bar = not args.quiet and sys.stderr.isatty()
    for p in procs:
        if p.kind == "field":
            p.argv += ["--memory", str(out / "field-memory.json"), *grace]
        elif p.kind == "recorder":
            shown = [] if args.quiet else ["--progress", "bar" if bar else "lines"]
            p.argv += ["--out", str(out / "run.mcap"), *shown, *grace]
        elif p.kind == "router":
            p.argv += grace
    return _run(Launcher(bin_dir, out, args.quiet, bar), procs, rf, args, n)


def _certs(rf: runfile.RunFile, host: str | None, n: int, out: Path, procs: list[Proc]) -> bool:
    """Whether the run is secure.  Certificates the file names must be there for every
    host started here; on one machine with none named, a fresh CA and one certificate per
    process go to OUT/certs (as local.sh made)."""
    if rf.insecure:
        return False
    hosts = rf.hosts(n) if host is None else [host]
    named = {h: rf.certs(h) for h in hosts}
    if any(where is not None for where in named.values()):
        for h, where in named.items():
            if where is None or not (where / f"{pki.CA_NAME}.pem").is_file():
                raise UsageError(
                    f"{rf.path}: host {h}: no certificates at {where} (dias-certs DIR "
                    "--robots N --bundle HOST=IDS makes one bundle per host)"
                )
        return True
    if host is not None:
        raise UsageError(
            f"{rf.path}: a run across hosts needs certs = DIR (one bundle per host: "
            "dias-certs --bundle), or insecure = true"
        )
    certs = out / "certs"
    shutil.rmtree(certs, ignore_errors=True)
    pki.make_run(certs, n, routers=list(rf.routers()))
    for p in procs:
        p.argv += ["--certs", str(certs)]
    return True


def _bin_dir() -> Path:
    """Where the dias commands are: beside this Python (a venv), else on PATH."""
    here = Path(sys.executable).parent
    if (here / "dias-agent").exists():
        return here
    found = shutil.which("dias-agent")
    if found is None:
        raise UsageError("dias-agent is not on PATH: install the project (pip install -e .)")
    return Path(found).parent


def _check_robots(bin_dir: Path, rf: runfile.RunFile, procs: list[Proc]) -> None:
    """Every robot's options, checked before anything starts (dias-agent --check): one
    robot per distinct entry of the file."""
    checked: set[str] = set()
    for p in procs:
        if p.kind != "agent":
            continue
        entry = rf.robot(p.robot)  # the same options but for its endpoints: checked once
        shape = repr((entry.host, entry.args, sorted(entry.network)))
        if shape in checked:
            continue
        checked.add(shape)
        done = subprocess.run(
            [str(bin_dir / p.argv[0]), *p.argv[1:], "--check", "--quiet"],
            capture_output=True,
            text=True,
        )
        if done.returncode != 0:
            why = (done.stderr.strip().splitlines() or ["bad options"])[-1]
            raise UsageError(f"{p.label}: {why}")


def _run(launcher: Launcher, procs: list[Proc], rf: runfile.RunFile, args, n: int) -> int:
    caught: list[int] = []

    def on_signal(signum: int, _frame) -> None:
        caught.append(128 + signum)
        raise KeyboardInterrupt

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    robots = [p for p in procs if p.kind == "agent"]
    helpers = [p for p in procs if p.kind in ("router", "field", "recorder")]
    failed: list[Proc] = []
    try:
        for p in procs:
            if p.kind == "agent" and p is robots[0]:
                launcher.say(_where(rf, procs, n, launcher.out))
            launcher.start(p)
            if p.kind == "recorder":
                launcher.await_ready(p, waits_for_viewer="--view" in p.argv + _recorder_args(rf))
        launcher.copy_output()
        finished = []
        for p in robots:
            if p.popen.wait() == 0:
                finished.append(p.robot)
            else:
                launcher.say(f"{p.label} was lost: {_tail(p.log)}")
        deadline = None if not robots else time.monotonic() + HELPERS_S
        for p in helpers:
            try:
                left = None if deadline is None else max(0.0, deadline - time.monotonic())
                if p.popen.wait(left) != 0:
                    failed.append(p)
            except subprocess.TimeoutExpired:
                pass  # stopped below; SIGTERM is a clean stop for a helper
        launcher.stop_all()
    except KeyboardInterrupt:
        launcher.stop_all()
        print(f"{PROG}: interrupted", file=sys.stderr)
        return caught[0] if caught else 130
    except BaseException:  # a recorder that never subscribed, say: nothing is left running
        launcher.stop_all()
        raise
    for p in failed:
        why = f"{p.label} exited with status {p.popen.returncode}: {_tail(p.log)}"
        print(f"{PROG}: error: {why}", file=sys.stderr)
    recorder = next((p for p in helpers if p.kind == "recorder"), None)
    if recorder is None:
        return 1 if failed or (robots and not finished) else 0
    if recorder in failed:
        print(f"{PROG}: error: recording incomplete", file=sys.stderr)
        return 1
    if robots and len(robots) == n and not finished:
        print(f"{PROG}: error: every robot was lost", file=sys.stderr)
        return 1
    launcher.say("scoring the recording")
    recording = launcher.out / "run.mcap"
    report = [str(launcher.bin / "dias-report"), str(recording), "--out", str(launcher.out)]
    if len(robots) == n and finished:  # all ran here: the recording must hold their finish
        report += ["--finished", ",".join(map(str, finished))]
    report += ["--quiet"] if args.quiet else []
    report += ["--no-figure"] if args.no_figure else []
    return subprocess.run(report).returncode


def _where(rf: runfile.RunFile, procs: list[Proc], n: int, out: Path) -> str:
    """The line said as the robots start: where the field is, how many robots run here."""
    field = next((p for p in procs if p.kind == "field"), None)
    seed = None if field is None else (option_value(field.argv, "--listen") or _file_listen(rf))
    robots = sum(p.kind == "agent" for p in procs)
    here = f"{robots} robots" if robots == n else f"{robots} of {n} robots here"
    at = f"field on {seed}, " if seed else ""
    return f"run {rf.run}: {at}{here}, output in {out}"


def _recorder_args(rf: runfile.RunFile) -> list[str]:
    return list((rf.recorder() or runfile.Entry(runfile.LOCAL_HOST)).args)


def _file_listen(rf: runfile.RunFile) -> str | None:
    field = rf.field()
    listen = [] if field is None else field.network.get("listen", [])
    return listen[0] if listen else None


def main(argv: list[str] | None = None) -> int:
    return run_tool(
        PROG,
        build_parser(),
        argv,
        launch,
        bad_input=(runfile.RunFileError, ScenarioError, pki.CertificateError, OSError),
    )


if __name__ == "__main__":
    raise SystemExit(main())
