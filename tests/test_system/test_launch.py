"""dias-launch's guarantees and every process ending with its run: a launcher killed outright
takes its processes with it, one interrupted stops them and says so (130), and a field and
a recorder started by hand, with no option for it, exit once the robots are done."""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest
from procs import BIN, ENV, run_file

from swarm.ports import free_ports

pytestmark = [pytest.mark.processes]


def _ours(run: str) -> list[str]:
    found = subprocess.run(["pgrep", "-af", "--", f"--run {run}"], capture_output=True, text=True)
    return [line for line in found.stdout.splitlines() if "pgrep" not in line]


def _until(condition, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.2)
    return condition()


def _started(rf: Path, run: str) -> subprocess.Popen:
    proc = subprocess.Popen(
        [str(BIN / "dias-launch"), str(rf), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    # the premise: the field, the recorder and the three robots are running
    assert _until(lambda: len(_ours(run)) == 5, 60), _ours(run)
    return proc


def test_a_launcher_killed_outright_takes_its_processes_with_it(tmp_path: Path) -> None:
    run = "orphans"
    proc = _started(run_file(tmp_path, run, "[swarm]\nperiod = 0.5\n"), run)
    proc.send_signal(signal.SIGKILL)  # no handler of its own runs
    proc.wait(10)
    assert _until(lambda: not _ours(run), 15), _ours(run)


def test_an_interrupted_launcher_stops_everything_and_says_so(tmp_path: Path) -> None:
    run = "interrupted"
    proc = _started(run_file(tmp_path, run, "[swarm]\nperiod = 0.5\n"), run)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "interrupted" in err, err
    assert not _ours(run)
    assert (tmp_path / "out" / "run.mcap").stat().st_size > 0  # the recording was kept


def test_a_field_and_a_recorder_started_by_hand_exit_when_the_robots_are_done(
    tmp_path: Path,
) -> None:
    """No --stay, no --exit-when-done: they go --grace seconds after the last robot."""
    run = "byhand"
    field, *robots = (f"tcp/127.0.0.1:{p}" for p in free_ports(4))
    scenario = ["--run", run, "--set", "paper3", "--trial", "0"]
    helpers = [
        subprocess.Popen([str(BIN / "dias-fieldsim"), *scenario, "--listen", field, "--grace",
                          "2", "--quiet"], env=ENV),
        subprocess.Popen([str(BIN / "dias-recorder"), "--run", run, "--connect", field,
                          "--out", str(tmp_path / "r.mcap"), "--grace", "2", "--quiet"],
                         stdout=subprocess.DEVNULL, env=ENV),
    ]  # fmt: skip
    time.sleep(2)
    agents = [
        subprocess.Popen([str(BIN / "dias-agent"), "--id", str(i), *scenario, "--listen", ep,
                          "--connect", field, "--quiet"], stderr=subprocess.DEVNULL, env=ENV)
        for i, ep in enumerate(robots)
    ]  # fmt: skip
    try:
        assert [a.wait(120) for a in agents] == [0, 0, 0]
        assert [h.poll() for h in helpers] == [None, None]  # the premise: they outlived them
        assert [h.wait(30) for h in helpers] == [0, 0]
    finally:
        for p in (*helpers, *agents):
            if p.poll() is None:
                p.kill()
    assert (tmp_path / "r.mcap").stat().st_size > 0
