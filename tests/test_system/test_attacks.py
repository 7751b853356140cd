"""Issue 10's attacks against a real secure swarm: deploy/local.sh, one process per robot.

A hostile peer (tests/attacker.py) joins before the robots and attacks for the whole run:
forged sources, consensus, samples and state, a replay of another run, a rogue field,
squatted tokens, oversized and far-future messages, a scan of the map and reads of the
scenario and status.  First it has no certificate of the run's CA, then it holds robot 1's
certificate and acts as robot 0 and as the field.  Either way the run's result equals the
unattacked one (timing aside), and what the attacker learnt is nothing.  Last, dias-report
is given hostile versions of the unattacked run's recording.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from paths import TESTS
from procs import BIN, ENV, LOCAL_SH

from dias.cli import sim_main
from dias.mcaplog import McapLog, read_mcap
from swarm.ports import free_ports
from swarm.wire import keys
from swarm.wire.codec import decode, encode
from swarm.wire.messages import MAX_T, Message, pack_array

pytestmark = [pytest.mark.processes]

ATTACKER = TESTS / "attacker.py"
SCENE = ["--set", "paper3", "--trial", "0"]
UNTIMED = ("timing", "decision_ms_median", "traffic")


def _local(out: Path, port: int, *extra: str) -> dict:
    proc = subprocess.run(
        ["bash", str(LOCAL_SH), *SCENE, "--out", str(out), "--port", str(port), "--quiet", *extra],
        capture_output=True,
        text=True,
        timeout=240,
        env=ENV,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads((out / "result.json").read_text())


def _scored(result: dict) -> dict:
    return {k: v for k, v in result.items() if k not in UNTIMED}


@pytest.fixture(scope="module")
def swarm(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The run's certificates, a recording of another run to replay, and the unattacked
    result."""
    tmp = tmp_path_factory.mktemp("attacks")
    certs = tmp / "certs"
    subprocess.run([str(BIN / "dias-certs"), str(certs), "--robots", "3"], check=True, timeout=60)
    other = tmp / "trial1.mcap"
    argv = ["--set", "paper3", "--trial", "1", "--record", str(other), "--out", str(tmp / "t1")]
    assert sim_main([*argv, "--quiet", "--no-figure"]) == 0
    (port,) = free_ports(1)
    clean = _local(tmp / "clean", port, "--certs", str(certs))
    return {"tmp": tmp, "certs": certs, "replay": other, "clean": clean}


def _attacked(swarm: dict, name: str, attacker: list[str]) -> tuple[dict, dict]:
    """The attacked run's result and the attacker's report."""
    tmp = swarm["tmp"]
    (port,) = free_ports(1)
    report = tmp / f"{name}-attacker.json"
    over = tmp / f"{name}-over"
    run = f"attacked-{name}"
    hostile = subprocess.Popen(
        [
            sys.executable,
            str(ATTACKER),
            "--run",
            run,
            "--connect",
            f"tls/127.0.0.1:{port}",
            "--replay",
            str(swarm["replay"]),
            "--duration",
            "120",
            "--until",
            str(over),
            "--report",
            str(report),
            *attacker,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # it is attacking, waiting for the field, when the run starts
        assert hostile.stdout is not None and hostile.stdout.readline() == "attacking\n"
        began = time.time()
        # paced (which changes when things happen, not what is decided), so that the run
        # outlasts the attacker's start on a loaded machine
        certs = ["--certs", str(swarm["certs"])]
        result = _local(tmp / name, port, "--run", run, *certs, "--period", "0.2")
        ended = time.time()
        over.touch()
        _, err = hostile.communicate(timeout=60)
    finally:
        hostile.kill()
    assert hostile.returncode == 0, err
    seen = json.loads(report.read_text())
    # the premise: it was attacking from before the run started until after it ended
    assert seen["first_sent"] < began and seen["last_sent"] > ended, (seen, began, ended)
    return result, seen


def test_an_attacker_without_a_certificate_changes_nothing_and_learns_nothing(swarm) -> None:
    result, seen = _attacked(swarm, "nocert", [])
    assert seen["sent"] > 1000  # and it attacked throughout the run (_attacked checks)
    assert _scored(result) == _scored(swarm["clean"])
    assert seen["scenario"] == seen["status"] == seen["detect_answers"] == 0
    for counts in result["traffic"].values():  # nothing of it even reached a robot
        assert counts["forged"] == counts["oversized"] == counts["out_of_window"] == 0
    assert result["traffic"] == swarm["clean"]["traffic"]


def test_an_insider_with_robot_1s_certificate_cannot_act_as_robot_0_or_the_field(swarm) -> None:
    certs = ["--certs", str(swarm["certs"]), "--identity", "robot-1"]
    result, seen = _attacked(swarm, "insider", certs)
    # first, that the attack landed during the run: every receiver counted it
    assert seen["sent"] > 1000 and seen["latest"] > 0
    traffic = result["traffic"]
    assert set(traffic) == {"0", "1", "2"}
    for robot, counts in traffic.items():
        # its messages under its own keys that name robot 0 as the sender (and, to robot 1,
        # any message in robot 1's name: a robot never hears itself)
        assert counts["forged"] > 0, (robot, counts)
    for robot in ("0", "2"):  # its iteration-10**6 message in its own name
        assert traffic[robot]["out_of_window"] > 0, (robot, traffic[robot])
    # then, that it changed nothing
    assert _scored(result) == _scored(swarm["clean"])
    # the scan, the scenario and the status are the field's and the supervisor's alone
    assert seen["detect_hits"] == seen["scenario"] == seen["status"] == 0
    # Not one of its messages got in: each robot accepted exactly what it accepted
    # unattacked.  (Its puts under robot 0's keys never reach the application: every
    # receiver's access rules drop them inside Zenoh, so they are not in these counts.)
    clean = swarm["clean"]["traffic"]
    assert {r: c["delivered"] for r, c in traffic.items()} == {
        r: c["delivered"] for r, c in clean.items()
    }
    print("insider:", json.dumps(seen), json.dumps(traffic))


STATE_BODY = {"position": (1.0, 1.0), "velocity": (0.0, 0.0), "mode": "warmup"}


def _hostile_copy(source: Path, name: str, extra: list[Message], before_finish: bool) -> Path:
    """The recording ``source`` with ``extra`` messages written on its run's own topics,
    either just before the robots' finish events or after them (the robots have left)."""
    path = source.with_name(f"{name}.mcap")
    records = list(read_mcap(source))
    run = next(topic for topic, *_ in records if topic.endswith("/field/run")).split("/")[1]
    first_finish = next(i for i, (_, data, _, _) in enumerate(records) if b"finish" in data)
    cut = first_finish if before_finish else len(records)
    with McapLog(path) as log:
        for topic, data, t, encoding in records[:cut]:
            log.write(topic, data, t, encoding)
        for msg in extra:
            log.write(keys.topic(run, msg), encode(msg), records[cut - 1][2])
        for topic, data, t, encoding in records[cut:]:
            log.write(topic, data, t, encoding)
    return path


def test_a_hostile_recording_is_scored_as_the_run_was_quickly_and_in_little_memory(
    swarm: dict,
) -> None:
    """The attacks of issue 10 on dias-report, each in a subprocess, on the unattacked run's
    own recording: the result is the unattacked one, in under 500 MB (a report streams the
    recording: a 1.68 GB flood once took 1.78 GB)."""
    source = swarm["tmp"] / "clean" / "run.mcap"
    est = next(
        m
        for _, d, _, enc in read_mcap(source)
        if enc == "msgpack" and (m := decode(d)).kind == "estimate"
    )
    huge = {**est.body, "mean": pack_array(np.zeros(520_000))}  # 4.2 MB, under the 4 MiB cap
    attacks = {
        "far-future": ([Message("state", 1, MAX_T, body=STATE_BODY)], True),
        # 100 copies of a robot's 4 MB estimate: 420 MB to read, none of it believed
        "estimate-flood": ([Message("estimate", 1, 3, body=huge)] * 100, True),
        "estimate-1e6": ([Message("estimate", 1, 10**6, body=est.body)], True),
        "late-sources": (
            [Message("sources", 1, 0, body={"ids": [0, 1, 2], "positions": [[0, 0]] * 3})],
            False,
        ),
    }
    _, said = _report(source, swarm["tmp"] / "clean-report")
    already = _skipped(said)  # what the unaltered recording's report skips (none, mostly)
    unattacked = {k: v for k, v in swarm["clean"].items() if k != "timing"}
    for name, (extra, before) in attacks.items():
        path = _hostile_copy(source, name, extra, before)
        out = swarm["tmp"] / f"{name}-report"
        peak_mb, said = _report(path, out)
        assert peak_mb < 500, (name, peak_mb)
        print(f"hostile recording {name}: peak {peak_mb:.0f} MB")
        result = json.loads((out / "result.json").read_text())
        scored = {k: v for k, v in result.items() if k != "timing"}
        differ = sorted(
            k for k in scored.keys() | unattacked.keys() if scored.get(k) != unattacked.get(k)
        )
        assert not differ, (name, differ, said)
        assert _skipped(said) == already + len(extra), (name, already, said)


def _report(path: Path, out: Path) -> tuple[float, str]:
    """dias-report on ``path`` in a subprocess: its peak memory (MB) and what it printed.

    The peak is the kernel's high-water mark of the process's own memory (``VmHWM``), not
    ``ru_maxrss``: Linux carries that over from the parent at fork and exec, so it gave
    the test worker's size (524 MB in a worker that had run other tests) for the report's."""
    probe = (
        "import re; from pathlib import Path; from dias.report import main; "
        f"rc = main([{str(path)!r}, '--out', {str(out)!r}, '--no-figure', '--quiet']); "
        "hwm = re.search(r'VmHWM:\\s+(\\d+) kB', Path('/proc/self/status').read_text()); "
        "print(rc, int(hwm.group(1)) / 1024)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0 and proc.stdout.split()[-2] == "0", (path, proc.stdout, proc.stderr)
    return float(proc.stdout.split()[-1]), proc.stdout


def _skipped(said: str) -> int:
    """How many messages a report said it skipped."""
    found = re.search(r"skipped (\d+) messages?", said)
    return int(found.group(1)) if found else 0
