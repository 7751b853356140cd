"""Issue 20's insider attacks against a real secure swarm: deploy/local.sh, one process
per robot, robot 1 gone bad (tests/faulty_transport.py) in each way the hostile tester
found.  Each test first shows that the fault happened (the receivers counted it), then
that the swarm paid no more than for losing robot 1 entirely: every source found, in at
most 1.5 times the unattacked run's iterations or the iterations without robot 1, whichever
is more, and every honest process ended well."""

from __future__ import annotations

import contextlib
import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from paths import TESTS
from procs import BIN, ENV, LOCAL_SH

from dias.mcaplog import read_mcap
from swarm.ports import free_ports
from swarm.wire.codec import decode

pytestmark = [pytest.mark.processes]

SCENE = ["--set", "paper3", "--trial", "0"]
FAULTY_ENV = {**ENV, "PYTHONPATH": os.pathsep.join([str(TESTS), ENV.get("PYTHONPATH", "")])}


def _local(out: Path, certs: Path, *extra: str, port: int | None = None) -> dict:
    port = port or free_ports(1)[0]
    cmd = ["bash", str(LOCAL_SH), *SCENE, "--out", str(out), "--port", str(port), "--quiet"]
    proc = subprocess.run(
        [*cmd, "--no-figure", "--certs", str(certs), *extra],
        capture_output=True,
        text=True,
        timeout=300,
        env=FAULTY_ENV,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads((out / "result.json").read_text())


def _faulty(tmp: Path, certs: Path, fault: str) -> tuple[dict, dict, Path]:
    """The run with robot 1 gone bad (``fault``: NAME[,NAME...]): its result, what robot 1
    did, and the output."""
    out = tmp / fault.replace(",", "+")
    report = tmp / f"{fault.replace(',', '+')}-did.json"
    args = f"--transport faulty_transport --fault {fault} --fault-report {report}"
    # a short start misleads only robots that may go on without some (--min-robots)
    swarm = ["--min-robots", "2"] if "short-start" in fault else []
    result = _local(out, certs, *swarm, "--robot", "1", args)
    return result, json.loads(report.read_text()), out


@pytest.fixture(scope="module")
def yardsticks(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The unattacked run, and the run that loses robot 1 as the swarm forms, in process:
    the processes' swarm equals it bit for bit (tests/test_system/test_runtime.py), and
    the default test run has no minute to spare."""
    from dias.sim import simulate
    from fieldsim import paper_trial

    tmp = tmp_path_factory.mktemp("faults")
    certs = tmp / "certs"
    subprocess.run([str(BIN / "dias-certs"), str(certs), "--robots", "3"], check=True, timeout=60)
    scenario = paper_trial("paper3", 0)
    clean = simulate(scenario, max_iters=1000)
    vanished = simulate(scenario, max_iters=1000, kills={1: 0})
    assert [r["robot"] for r in vanished["robots_lost"]] == [1]
    assert clean["all_found"] and vanished["all_found"]
    allowed = max(1.5 * clean["iterations"], vanished["iterations"])
    print(
        f"unattacked: {clean['iterations']} iterations; without robot 1: "
        f"{vanished['iterations']}; allowed: {allowed:g}"
    )
    return {"tmp": tmp, "certs": certs, "allowed": allowed}


def _counted(result: dict, counter: str) -> int:
    """How many times robots 0 and 2 counted ``counter``."""
    return sum(result["traffic"][r].get(counter, 0) for r in ("0", "2"))


def _against_robot_1(result: dict) -> int:
    return sum(result["traffic"][r].get("by_sender", {}).get("1", 0) for r in ("0", "2"))


def _log(out: Path, name: str) -> str:
    return (out / "logs" / f"{name}.log").read_text()


PREMISES = {
    # the field refused every scan query, and none found a source
    "detect-scan": lambda r, did, out: (
        did["scan queries"] > 100
        and "scan hits" not in did
        and int(_log(out, "field").split(" refused")[0].rsplit(" ", 1)[1]) >= did["scan queries"]
    ),
    "fake-sources": lambda r, did, out: _counted(r, "unconfirmed") > 0 < _against_robot_1(r),
    "gossip-extreme": lambda r, did, out: _counted(r, "implausible") > 0 < _against_robot_1(r),
    "sample-extreme": lambda r, did, out: _counted(r, "implausible") > 0 < _against_robot_1(r),
    "sample-flood": lambda r, did, out: _counted(r, "implausible") > 0 < _against_robot_1(r),
    "stall": lambda r, did, out: _counted(r, "late") > 0 and _counted(r, "given_up") == 2,
    "slow-walk": lambda r, did, out: _counted(r, "late") > 0 and _counted(r, "given_up") == 2,
    "key-flood": lambda r, did, out: (
        "topics from one sender" in (out / "logs" / "recorder.out").read_text()
    ),
    "huge-puts": lambda r, did, out: (
        "from one sender" in (out / "logs" / "recorder.out").read_text()
    ),
    "fake-start": lambda r, did, out: did["fake start"] == 1,
    "t-poison": lambda r, did, out: (
        did["poisoned"] == 1 and "dropped 1 invalid" in _log(out, "field")
    ),
    # its token was there from the start, and the others did not take the rejoin way
    "short-start": lambda r, did, out: (
        did["short tokens"] == 1
        and r["robots_missing"] == []
        and not any("started without" in _log(out, f"agent-{i}") for i in (0, 2))
    ),
}


GROUPS: tuple[tuple[str, ...], ...] = (
    # faults on different messages, at once: each is checked by its own premise
    ("detect-scan", "fake-sources", "sample-extreme", "sample-flood"),
    ("gossip-extreme",),  # with the three above, 83 iterations: robot 1 then holds a cell
    # and gives the others nothing of it, which costs more than losing it (79)
    ("key-flood", "huge-puts", "fake-start", "t-poison", "short-start"),
    ("stall",),
    ("slow-walk",),
)
"""The faults run together (the default test run's time); DIAS_FAULTS_APART=1 runs each
alone, as docs/security.md's table was measured."""
if os.environ.get("DIAS_FAULTS_APART"):
    GROUPS = tuple((f,) for g in GROUPS for f in g)


@pytest.mark.parametrize("faults", GROUPS, ids=["+".join(g) for g in GROUPS])
def test_a_faulty_robot_costs_the_swarm_no_more_than_losing_it(yardsticks, faults) -> None:
    result, did, out = _faulty(yardsticks["tmp"], yardsticks["certs"], ",".join(faults))
    for fault in faults:
        assert PREMISES[fault](result, did, out), (fault, did, result["traffic"])
    assert result["all_found"], result["sources"]
    assert result["iterations"] <= yardsticks["allowed"], result["iterations"]
    for robot in (0, 2):  # the honest processes ended well
        assert "finished after" in _log(out, f"agent-{robot}").splitlines()[-1]
    assert "answered" in _log(out, "field").splitlines()[-1]
    print(
        f"{'+'.join(faults)}: {result['iterations']} iterations; robot 1 did {did}; robots 0 "
        f"and 2 counted against it {_against_robot_1(result)}"
    )


def test_a_fake_start_does_not_blank_the_view_and_a_poisoned_time_leaves_a_sound_memory(
    yardsticks,
) -> None:
    """The viewer's channels got 0 frames after one fake start; a detect at t = 2^62 left a
    field memory that a restarted field refused."""
    from fieldsim import paper_trial
    from fieldsim.service import FieldService

    tmp = yardsticks["tmp"]
    runs = {f: tmp / "+".join(g) for g in GROUPS for f in g}
    if not (runs["fake-start"] / "run.mcap").exists():
        pytest.skip("runs after the parametrised faults")
    records = list(read_mcap(runs["fake-start"] / "run.mcap"))
    starts = [decode(d) for t, d, _, e in records if e == "msgpack" and t.endswith("/run")]
    assert any(b'"max_iters": 1,' in m.body["info"] for m in starts if m.sender == 1)
    poses = [t for t, *_ in records if t == "/poses"]
    assert len(poses) >= 20, sorted({t for t, *_ in records})[:20]
    memory = json.loads((runs["t-poison"] / "field-memory.json").read_text())
    FieldService(paper_trial("paper3", 0), seed=0).recall(memory["memory"])


IMPOSTOR = """
import sys, time, zenoh
from pathlib import Path
from swarm.net.zsession import make_config
from swarm.wire import keys
endpoint, certs, run, stop = sys.argv[1:]
cfg = make_config(connect=[endpoint], certs=Path(certs), identity="robot-1", run=run)
# in at once when the field listens, before local.sh starts the robots
retry = '{"period_init_ms": 20, "period_max_ms": 50, "period_increase_factor": 1.0}'
cfg.insert_json5("connect/retry", retry)
session = zenoh.open(cfg)
while not list(session.liveliness().get(keys.alive(run, "field"), timeout=0.2)):
    time.sleep(0.05)  # connected once the field is seen: then take robot 1's token
token = session.liveliness().declare_token(keys.alive(run, 1))
print("holding", flush=True)
while not Path(stop).exists():
    time.sleep(0.1)
"""


def test_a_second_session_under_robot_1s_identity_does_not_keep_robot_1_out(
    yardsticks, tmp_path
) -> None:
    """A copy of robot 1's key held its token first: the genuine robot 1 was refused at
    iteration 0 ("already running").  Now it is warned and takes part."""
    (port,) = free_ports(1)
    stop = tmp_path / "stop"
    argv = [f"tls/127.0.0.1:{port}", str(yardsticks["certs"]), "impostor", str(stop)]
    impostor = subprocess.Popen(
        [sys.executable, "-c", IMPOSTOR, *argv], stdout=subprocess.PIPE, text=True, env=ENV
    )
    try:
        out = tmp_path / "second-session"
        # robot 1 asks whether its id is taken once the copy's token reaches it: in this
        # order on any machine (else robot 1 may start first, and see nothing taken)
        victim = ("--robot", "1", "--transport faulty_transport --fault copied-key")
        result = _local(out, yardsticks["certs"], "--run", "impostor", *victim, port=port)
    finally:
        stop.touch()
        impostor.wait(30)
    assert impostor.stdout is not None and impostor.stdout.read() == "holding\n"
    said = _log(out, "agent-1")
    assert "robot id 1 is already running" in said, said  # the premise: it was taken
    assert "finished after" in said.splitlines()[-1]
    assert result["all_found"] and not result["robots_lost"]
    assert result["iterations"] <= yardsticks["allowed"]


def test_a_connection_burst_at_start_does_not_stop_the_run(yardsticks, tmp_path) -> None:
    """5 s of TCP connect-and-close from 4 threads on the field's port, from the moment it
    listens: every robot gave up waiting for the field after 30 s (Zenoh's TLS listener
    sleeps 100 ms after each failed handshake).  Now the field's gate closes them unseen
    by Zenoh, and the run completes."""
    (port,) = free_ports(1)
    count = [0]

    def burst() -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until the field listens
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 1):
                break
            time.sleep(0.01)
        end = time.monotonic() + 5
        while time.monotonic() < end:
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 1):
                count[0] += 1

    threads = [threading.Thread(target=burst) for _ in range(4)]
    for t in threads:
        t.start()
    began = time.monotonic()
    result = _local(tmp_path / "burst", yardsticks["certs"], port=port)
    took = time.monotonic() - began
    for t in threads:
        t.join()
    closed = int(_log(tmp_path / "burst", "field").split("its gate closed ")[1].split()[0])
    # the premise: more than 30 s of Zenoh's 100 ms sleeps, the robots' wait for the field
    assert count[0] > 300 and closed > 300, (count, closed)
    assert result["all_found"] and not result["robots_lost"]
    print(
        f"burst: {count[0]} connections, {closed} closed by the gate; the run took "
        f"{took:.1f} s, {result['iterations']} iterations"
    )
