"""deploy/local.sh as a launcher: bad input refused at once, lost robots listed, a dead
recorder failing the run; real processes on loopback."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from procs import ENV, LOCAL_SH, local_cmd

from swarm.net.watch import wait_for_iteration
from swarm.ports import free_ports

pytestmark = [pytest.mark.processes]


@pytest.mark.parametrize(
    "argv, says",
    [
        (["-p", "beta=nan"], "beta must be a finite number"),
        (["--loss", "2"], "loss probability"),
        (["--policy", "nope"], "unknown policy 'nope'"),
        (["--run", "a/b"], "run name"),
        (["--run", ".."], "run name"),  # outputs and certs are named after it
        (["--port", "0"], "--port"),
        (["--start-timeout", "nan"], "--start-timeout"),
        (["--period", "-1"], "--period"),
        (["--period", "inf"], "--period"),
    ],
)
def test_local_sh_refuses_bad_input_at_once(tmp_path, argv, says) -> None:
    """Checked before any process starts: one line, exit 2, no process log written."""
    proc = subprocess.run(
        ["bash", str(LOCAL_SH), *argv, "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=60,
        env=ENV,
    )
    assert proc.returncode == 2, proc.stderr
    assert says in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert not (tmp_path / "o" / "logs").exists() or not any((tmp_path / "o" / "logs").iterdir())


def _local_until(
    tmp_path: Path, run: str, key: str, t: int, *extra: str
) -> tuple[subprocess.Popen, Path]:
    """local.sh (insecure, so this test's session can watch) running paper3 trial 0, returned
    once some message on ``key`` reached iteration ``t``."""
    (port,) = free_ports(1)
    out = tmp_path / run
    proc = subprocess.Popen(
        local_cmd(
            "--run",
            run,
            "--port",
            str(port),
            "--insecure",
            "--out",
            str(out),
            *extra,
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    assert proc.stderr is not None
    for line in proc.stderr:  # the field and the recorder are up; robots start now
        if "field on" in line:
            break
    assert wait_for_iteration(f"tcp/127.0.0.1:{port}", key, t, 60), "the run stopped before t"
    return proc, out


def _pid_of(pattern: str) -> int:
    found = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True).stdout
    pids = [int(p) for p in found.split()]
    assert len(pids) == 1, (pattern, pids)
    return pids[0]


def test_a_robot_killed_at_iteration_10_is_listed_and_the_others_find_every_source(
    tmp_path,
) -> None:
    proc, out = _local_until(tmp_path, "killed", "dias/killed/robot/1/estimate", 10)
    os.kill(_pid_of("dias-agent --id 1 --run killed"), signal.SIGKILL)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    result = json.loads((out / "result.json").read_text())
    assert result["all_found"]
    lost = result["robots_lost"]
    assert [x["robot"] for x in lost] == [1] and 10 <= lost[0]["at"] <= 40, lost
    assert "robot 1 was lost" in err
    assert (
        subprocess.run(["pgrep", "-f", "--", "--run killed"], capture_output=True).returncode == 1
    )


def test_a_recorder_killed_mid_run_fails_the_run_loudly(tmp_path) -> None:
    proc, out = _local_until(tmp_path, "norec", "dias/norec/robot/0/estimate", 10)
    os.kill(_pid_of("dias-recorder --run norec"), signal.SIGKILL)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 1, err
    assert "recording incomplete" in err
    assert not (out / "result.json").exists()
    assert subprocess.run(["pgrep", "-f", "--", "--run norec"], capture_output=True).returncode == 1


def test_a_field_killed_and_restarted_is_waited_for_and_the_run_carries_on(tmp_path) -> None:
    """SIGKILL the field at iteration 10 and start it again 3 s later (longer than the
    2 s a peer may cost the others per iteration: the deadlines stand still while the
    field is away, so the robot caught waiting for it is not late) with the same
    command line: it takes up its memory file (where each robot last sensed, the ids it
    handed out), the robots wait for it and carry on, and the run ends as it would have.
    The noise is keyed by (seed, robot, iteration), so the result is the unbroken run's."""
    proc, out = _local_until(tmp_path, "fieldless", "dias/fieldless/robot/0/estimate", 10)
    pid = _pid_of("dias-fieldsim --run fieldless")
    argv = Path(f"/proc/{pid}/cmdline").read_bytes().rstrip(b"\0").split(b"\0")
    os.kill(pid, signal.SIGKILL)
    time.sleep(3.0)
    with (out / "logs" / "field-restarted.log").open("w") as log:
        field = subprocess.Popen([a.decode() for a in argv], stderr=log, env=ENV, cwd=os.getcwd())
    try:
        _, err = proc.communicate(timeout=180)
        assert proc.returncode == 0, err
        assert field.wait(timeout=30) == 0  # --grace 0: it left with the robots
    finally:
        if field.poll() is None:
            field.kill()
    assert "carrying on from" in (out / "logs" / "field-restarted.log").read_text()
    result = json.loads((out / "result.json").read_text())
    assert result["all_found"] and not result["robots_lost"]
    from dias.sim import simulate
    from fieldsim import paper_trial

    unbroken = simulate(paper_trial("paper3", 0))
    for key in ("iterations", "trajectories", "sources", "wrmse"):
        assert result[key] == unbroken[key], key
    assert (
        subprocess.run(["pgrep", "-f", "--", "--run fieldless"], capture_output=True).returncode
        == 1
    )


def test_a_robot_killed_and_restarted_with_rejoin_takes_back_a_cell(tmp_path) -> None:
    """SIGKILL robot 1 at iteration 10, start it again with its command line and --rejoin:
    it announces the iteration it joins at, the others count it in from there (none of
    them waits out a deadline for it), it holds a cell again and the swarm finds every
    source with all three robots finishing."""
    # robots at 5 Hz, so that the run is still going when the new process is up (1-2 s)
    proc, out = _local_until(
        tmp_path, "rejoin", "dias/rejoin/robot/1/estimate", 10, "--period", "0.2"
    )
    pid = _pid_of("dias-agent --id 1 --run rejoin")
    argv = [a.decode() for a in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0") if a]
    os.kill(pid, signal.SIGKILL)
    time.sleep(1.0)
    log_path = out / "logs" / "agent-1-rejoined.log"
    with log_path.open("w") as log:
        robot = subprocess.Popen([*argv, "--rejoin"], stderr=log, env=ENV, cwd=os.getcwd())
    try:
        _, err = proc.communicate(timeout=180)
        assert robot.wait(timeout=30) == 0, log_path.read_text()
    finally:
        if robot.poll() is None:
            robot.kill()
    assert proc.returncode == 0, err
    said = log_path.read_text()
    assert "rejoined after iteration" in said, said
    result = json.loads((out / "result.json").read_text())
    assert result["all_found"] and not result["robots_lost"], result["robots_lost"]
    (back,) = result["robots_rejoined"]
    assert back["robot"] == 1 and 10 <= back["lost_at"] < back["at"], back
    first_back = f"rejoined after iteration {back['at']}"  # and its first back is at + 1
    assert f"{first_back}, " in said and f"its first iteration back is {back['at'] + 1}" in said
    # nobody waited for it: no collect or request of the survivors hit its deadline
    assert result["traffic"]["0"]["timeouts"] == 0 and result["traffic"]["2"]["timeouts"] == 0
    # it took a cell again: its estimates after the join cover part of the map
    from dias.report import load_recording

    rec = load_recording(out / "run.mcap")
    cells = [
        sum(bin(byte).count("1") for byte in m.body["cell"])  # the grid points it holds
        for m in rec.messages
        if m.kind == "estimate" and m.sender == 1 and m.t >= back["at"]
    ]
    assert cells and min(cells) > 0, cells
    assert (
        subprocess.run(["pgrep", "-f", "--", "--run rejoin"], capture_output=True).returncode == 1
    )


def test_no_output_is_written_through_a_link_planted_in_the_output_folder(tmp_path) -> None:
    """Issue 20: links planted where a run writes its logs, memory, result and figure are
    replaced by new files; the files they point to are untouched."""
    out, victim = tmp_path / "out", tmp_path / "victim"
    victim.write_text("untouched\n")
    (out / "logs").mkdir(parents=True)
    planted = [
        *(out / "logs" / f"{n}" for n in ("field.log", "recorder.log", "agent-0.log")),
        out / "logs" / "recorder.out",
        out / "field-memory.json",
        out / "result.json",
        out / "run.png",
    ]
    for p in planted:
        p.symlink_to(victim)
    assert all(p.is_symlink() for p in planted)  # the premise
    proc = subprocess.run(
        local_cmd("--max-iters", "3", "--out", str(out)),
        capture_output=True,
        text=True,
        timeout=180,
        env=ENV,
    )
    assert proc.returncode == 0, proc.stderr
    assert victim.read_text() == "untouched\n"
    for p in planted:
        assert not p.is_symlink() and p.is_file(), p
    assert json.loads((out / "result.json").read_text())["iterations_run"] == 3


def test_a_logs_folder_that_is_a_link_is_refused_at_once(tmp_path) -> None:
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    elsewhere.mkdir()
    out.mkdir()
    (out / "logs").symlink_to(elsewhere)
    proc = subprocess.run(
        local_cmd("--out", str(out)), capture_output=True, text=True, timeout=60, env=ENV
    )
    assert proc.returncode == 2 and "is a symbolic link" in proc.stderr, proc.stderr
    assert proc.stderr.count("\n") == 1 and not list(elsewhere.iterdir())
