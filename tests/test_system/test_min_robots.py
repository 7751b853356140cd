"""A swarm that starts without a missing robot (--min-robots, in the run file): one that
comes late joins the running swarm, one that died before the swarm formed is named missing
in result.json, and the run is scored either way.  Real processes on loopback with mutual
TLS, started from one run file as two hosts: dias-launch for one, the test for the other."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
from procs import BIN, ENV, make_certs, run_file

from swarm.ports import free_ports

pytestmark = [pytest.mark.processes]


def _run_file(tmp: Path, run: str, late: int, period: float, timeout: float = 10) -> Path:
    """paper3 trial 0, robot ``late`` on a host of its own ("late"), the rest on "base"."""
    certs = make_certs(tmp / "certs")
    field, *robots = free_ports(4)
    seed = f"tls/127.0.0.1:{field}"
    entries = "".join(
        f'[[robot]]\nid = {i}\nhost = "{"late" if i == late else "base"}"\n'
        f'listen = ["tls/127.0.0.1:{port}"]\nconnect = ["{seed}"]\n'
        for i, port in enumerate(robots)
    )
    body = f"""[swarm]
start_timeout = {timeout}
min_robots = 2
period = {period}
grace = 1
[field]
host = "base"
listen = ["{seed}"]
[recorder]
host = "base"
connect = ["{seed}"]
{entries}"""
    return run_file(tmp, run, body, certs)


def _launch_base(rf: Path) -> subprocess.Popen:
    cmd = [str(BIN / "dias-launch"), str(rf), "--host", "base", "--quiet", "--no-figure"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)


def _robot(rf: Path, i: int, log: Path) -> subprocess.Popen:
    with log.open("w") as err:
        return subprocess.Popen(
            [str(BIN / "dias-agent"), "--config", str(rf), "--id", str(i)], stderr=err, env=ENV
        )


@pytest.fixture(scope="module")
def late_start(tmp_path_factory):
    """Robot 2 held back 40 s, in a thread: the early kill runs meanwhile (both wait more
    than they compute).  Yields (the run's folder, a function that waits for its end and
    returns the base launcher's and robot 2's exit statuses and stderr)."""
    tmp = tmp_path_factory.mktemp("late")
    rf = _run_file(tmp, "late-start", late=2, period=0.5)
    ended: dict[str, object] = {}

    def run() -> None:
        base = _launch_base(rf)
        try:
            time.sleep(40)
            late = _robot(rf, 2, tmp / "robot-2.log")
            ended["late"] = late.wait(timeout=120)
            ended["base"] = (base.wait(timeout=60), base.stderr.read())
        finally:
            if base.poll() is None:
                base.kill()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()

    def finished() -> dict[str, object]:
        thread.join(240)
        return ended

    yield tmp, finished
    thread.join(240)


def test_a_robot_killed_before_the_swarm_forms_is_named_missing(tmp_path: Path, late_start) -> None:
    rf = _run_file(tmp_path, "early-kill", late=1, period=0.0, timeout=6)
    doomed = _robot(rf, 1, tmp_path / "robot-1.log")
    time.sleep(2)  # it is up and waiting for the field, which is not there yet
    assert doomed.poll() is None
    doomed.send_signal(signal.SIGKILL)
    assert doomed.wait(timeout=10) == -signal.SIGKILL  # the premise: it died, unformed
    base = _launch_base(rf)
    _, err = base.communicate(timeout=120)
    assert base.returncode == 0, err
    logs = tmp_path / "out" / "logs"
    for i in (0, 2):
        text = (logs / f"agent-{i}.log").read_text()
        assert "going on without robots 1" in text and "finished after" in text
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    assert result["robots_missing"] == [{"robot": 1, "joined_at": None}]
    assert result["robots_lost"] == []
    assert {s["found_by"] for s in result["sources"]} <= {0, 2}


def test_a_robot_held_back_40_s_joins_the_swarm_that_went_on_without_it(late_start) -> None:
    tmp, finished = late_start
    ended = finished()
    assert ended.get("late") == 0, (tmp / "robot-2.log").read_text()
    status, err = ended["base"]
    assert status == 0, err
    logs = tmp / "out" / "logs"
    # the premise: robots 0 and 1 went on at their timeout, before robot 2 existed
    for i in (0, 1):
        assert "going on without robots 2" in (logs / f"agent-{i}.log").read_text()
    own = (tmp / "robot-2.log").read_text()
    assert "the swarm has started without this robot" in own and "rejoined after" in own
    result = json.loads((tmp / "out" / "result.json").read_text())
    assert result["all_found"]
    [missing] = result["robots_missing"]
    back = re.search(r"rejoined after iteration (\d+)", own)
    assert missing["robot"] == 2 and back and missing["joined_at"] == int(back.group(1)) > 0
    assert result["robots_lost"] == [] and result["robots_rejoined"] == []
    assert len(result["trajectories"][2]) > 1  # it moved once it was in
