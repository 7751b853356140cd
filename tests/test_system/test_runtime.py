"""The Zenoh runtime with real processes on loopback: one process per robot.

These start real ``dias-fieldsim``, ``dias-recorder`` and ``dias-agent``
processes (through ``deploy/local.sh`` or directly), talk over TCP on
127.0.0.1, and compare what they did with the in-process swarm, bit for bit.
"""

from __future__ import annotations

import json
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest
from procs import BIN, ENV, LOCAL_SH
from zenoh_waits import wait_for_requests, wait_for_token

from agent.settings import Settings
from dias.mcaplog import read_mcap
from dias.sim import simulate
from fieldsim import paper_trial
from swarm.ports import free_ports
from swarm.wire.codec import decode
from swarm.wire.messages import run_event_info

pytestmark = [pytest.mark.processes]


def start(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [str(BIN / cmd[0]), *cmd[1:]], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def stop(*procs: subprocess.Popen) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


@pytest.fixture(scope="module")
def local_run(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("local")
    proc = subprocess.run(
        ["bash", str(LOCAL_SH), "--set", "paper3", "--trial", "0", "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=180,
        env=ENV,
    )
    return out, proc


def test_processes_match_in_process_swarm_exactly(local_run) -> None:
    out, proc = local_run
    assert proc.returncode == 0, proc.stderr
    assert "all 3 sources found" in proc.stdout
    zenoh = json.loads((out / "result.json").read_text())
    sim = simulate(paper_trial("paper3", 0))
    assert zenoh["iterations"] == sim["iterations"] and zenoh["all_found"]
    for key in ("trajectories", "modes", "targets", "sources", "wrmse", "path_length"):
        assert zenoh[key] == sim[key], key
    assert (out / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("set_name", "trial", "policy", "max_iters", "params"),
    [
        # GMES: every sample to every peer, seeded random draws, held targets
        ("paper3", 0, "gmes", 25, []),
        # DIAS+ on a hard map, stopping by itself: no supervisor decides when it ends
        ("hard4", 1, "dias_plus", 300, ["--stop", "self"]),
    ],
    ids=["gmes", "dias_plus-stop-self"],
)
def test_other_policies_match_in_process_swarm_exactly(
    tmp_path, set_name, trial, policy, max_iters, params
) -> None:
    out = tmp_path / policy
    args = ["--set", set_name, "--trial", str(trial), "--policy", policy]
    proc = subprocess.run(
        ["bash", str(LOCAL_SH), *args, "--max-iters", str(max_iters), *params, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        env=ENV,
    )
    assert proc.returncode == 0, proc.stderr
    zenoh = json.loads((out / "result.json").read_text())
    settings = Settings(stop=params[1]) if params else Settings()
    sim = simulate(
        paper_trial(set_name, trial), policy=policy, max_iters=max_iters, settings=settings
    )
    assert zenoh["iterations"] == sim["iterations"]
    for key in ("trajectories", "modes", "targets", "sources", "wrmse", "stop"):
        assert zenoh[key] == sim[key], key
    if params:  # it stopped by itself, having found everything, before the cap
        assert zenoh["stop"]["at"] < max_iters and zenoh["stop"]["missed"] == 0


def test_recording_holds_every_published_message(local_run) -> None:
    out, _ = local_run
    counts: Counter[str] = Counter()
    published: dict[int, int] = {}
    for topic, data, _t, encoding in read_mcap(out / "run.mcap"):
        if encoding != "msgpack":
            continue
        msg = decode(data)
        if "/robot/" not in topic:
            continue
        if msg.kind == "run" and run_event_info(msg).get("stats"):
            published[msg.sender] = run_event_info(msg)["stats"]["published"]
        else:
            counts[msg.sender] += 1
    # a robot's finish message counts what it published before it, start included
    assert published and set(published) == {0, 1, 2}
    assert dict(counts) == published


def test_duplicate_and_out_of_range_ids(tmp_path) -> None:
    field_port, a, b = free_ports(3)
    seed = f"tcp/127.0.0.1:{field_port}"
    field = start(["dias-fieldsim", "--run", "dup", "--listen", seed, "--quiet"])
    first = start(
        [
            "dias-agent",
            "--id",
            "0",
            "--run",
            "dup",
            "--listen",
            f"tcp/127.0.0.1:{a}",
            "--connect",
            seed,
            "--start-timeout",
            "20",
            "--quiet",
        ]
    )
    try:
        wait_for_token(seed, "dup", 0)  # a fixed sleep was too short on a loaded machine
        second = subprocess.run(
            [
                str(BIN / "dias-agent"),
                "--id",
                "0",
                "--run",
                "dup",
                "--listen",
                f"tcp/127.0.0.1:{b}",
                "--connect",
                seed,
                "--start-timeout",
                "10",
                "--quiet",
            ],
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert second.returncode == 2
        assert "already running" in second.stderr and "Traceback" not in second.stderr
        assert len(second.stderr.strip().splitlines()) == 1
    finally:
        stop(first, field)
    bad = subprocess.run(
        [str(BIN / "dias-agent"), "--id", "3", "--run", "x"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert bad.returncode == 2 and "out of range" in bad.stderr and "Traceback" not in bad.stderr


def test_unreachable_endpoint_and_absent_field_are_bounded() -> None:
    (closed,) = free_ports(1)
    proc = subprocess.run(
        [
            str(BIN / "dias-agent"),
            "--id",
            "0",
            "--run",
            "lonely",
            "--robots",
            "1",
            "--connect",
            f"tcp/127.0.0.1:{closed}",
            "--start-timeout",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1, proc.stderr
    assert "the field" in proc.stderr and "Traceback" not in proc.stderr


def test_third_party_client_watches_the_swarm(tmp_path) -> None:
    """The `zenoh` command of zenoh-cli sees the swarm's keys, tokens and the field."""
    zenoh_cli = BIN / "zenoh"
    if not zenoh_cli.exists():
        pytest.fail("zenoh-cli is a test dependency: pip install -e '.[test]'")
    field_port, agent_port = free_ports(2)
    seed = f"tcp/127.0.0.1:{field_port}"
    cli = [str(zenoh_cli), "--connect", seed, "--cfg", "scouting/multicast/enabled:false"]
    field = start(
        [
            "dias-fieldsim",
            "--run",
            "watch",
            "--robots",
            "1",
            "--listen",
            seed,
            "--grace",
            "0",
            "--quiet",
        ]
    )
    watcher = subprocess.Popen(
        [*cli, "subscribe", "-k", "dias/watch/**", "--line", "{key}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        time.sleep(1.5)
        info = subprocess.run(
            [*cli, "get", "-s", "dias/watch/field/info", "--decoder", "text"],
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert '"robots": 1' in info.stdout, info.stdout + info.stderr
        tokens = subprocess.run(
            [*cli, "liveliness", "get", "-k", "dias/watch/alive/*"],
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert "dias/watch/alive/field" in tokens.stdout, tokens.stdout + tokens.stderr
        agent = subprocess.run(
            [
                str(BIN / "dias-agent"),
                "--id",
                "0",
                "--run",
                "watch",
                "--robots",
                "1",
                "--listen",
                f"tcp/127.0.0.1:{agent_port}",
                "--connect",
                seed,
                "--max-iters",
                "5",
                "--quiet",
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert agent.returncode == 0, agent.stderr
        time.sleep(1.0)
    finally:
        watcher.send_signal(signal.SIGINT)
        try:
            seen, _ = watcher.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            watcher.kill()
            seen, _ = watcher.communicate()
        stop(field)
    for key in ("dias/watch/robot/0/state", "dias/watch/robot/0/estimate", "dias/watch/field/run"):
        assert key in seen, key


def test_a_dead_peer_is_not_waited_for() -> None:
    """SIGKILL one robot mid-run: the others notice at once (liveliness) and finish."""
    ports = free_ports(4)
    seed = f"tcp/127.0.0.1:{ports[0]}"
    common = ["--run", "die", "--set", "paper3", "--trial", "2", "--max-iters", "300"]
    field = start(["dias-fieldsim", *common[:6], "--listen", seed, "--quiet"])
    agents = [
        start(
            [
                "dias-agent",
                "--id",
                str(i),
                *common,
                "--listen",
                f"tcp/127.0.0.1:{ports[i + 1]}",
                "--connect",
                seed,
            ]
        )
        for i in range(3)
    ]
    try:
        wait_for_requests(seed, "die", 30)  # the swarm is iterating
        agents[2].kill()
        for p in agents[:2]:
            assert p.wait(120) == 0, p.stderr.read()
        assert "finished after" in agents[0].stderr.read()
    finally:
        stop(*agents, field)


def test_a_dead_field_ends_the_run_with_a_message() -> None:
    """A field that does not come back within --field-wait ends the robot: exit 1, one line."""
    ports = free_ports(2)
    seed = f"tcp/127.0.0.1:{ports[0]}"
    common = ["--run", "nofield", "--robots", "1"]
    # a tiny found radius: the robot keeps searching until the field disappears
    field = start(["dias-fieldsim", *common, "--found-radius", "1e-6", "--listen", seed, "--quiet"])
    agent = start(
        [
            "dias-agent",
            "--id",
            "0",
            *common,
            "--listen",
            f"tcp/127.0.0.1:{ports[1]}",
            "--connect",
            seed,
            "-p",
            "timeout=1",
            "--field-wait",
            "2",
            "--quiet",
        ]
    )
    try:
        wait_for_requests(seed, "nofield", 20)
        assert agent.poll() is None, "the robot should still be searching"
        field.kill()
        assert agent.wait(30) == 1
        err = agent.stderr.read()
        assert "the field has been gone for 2 s" in err and "Traceback" not in err
    finally:
        stop(agent, field)
