"""dias-recorder as a real process on loopback: what it records, and how it stops."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from dias.mcaplog import read_mcap
from dias.recorder import main as recorder_main
from swarm.ports import free_port
from swarm.wire import keys
from swarm.wire.codec import decode, encode
from swarm.wire.messages import Message

pytestmark = [pytest.mark.processes]

RUN = "t1"
READY = "recording "


def _wait_listening(port: int, proc: subprocess.Popen, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while True:
        assert proc.poll() is None, "the recorder exited early"
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        assert time.monotonic() < deadline, "the recorder never listened"
        time.sleep(0.05)


@contextlib.contextmanager
def _recorder(out: Path, *extra: str) -> Iterator[tuple[subprocess.Popen, str]]:
    """A running dias-recorder listening on a free port, killed at the end whatever happens."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    cmd = [sys.executable, "-m", "dias.recorder", "--run", RUN, "--listen", endpoint]
    proc = subprocess.Popen(
        [*cmd, "--out", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        if "--quiet" in extra:  # no ready note: wait until it listens
            _wait_listening(port, proc)
        else:
            assert proc.stderr is not None
            line = proc.stderr.readline()
            assert line.startswith("warning: supervisor runs without --certs"), line
            line = proc.stderr.readline()  # the ready note: subscribers are declared
            assert READY in line, line + proc.stderr.read()
        yield proc, endpoint
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=10)


@contextlib.contextmanager
def _session(endpoint: str) -> Iterator[zenoh.Session]:
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("connect/endpoints", json.dumps([endpoint]))
    session = zenoh.open(cfg)
    try:
        yield session
    finally:
        session.close()


def _publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """A reliable publisher, returned once the recorder's subscriber is known to match it."""
    pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    deadline = time.monotonic() + 5
    while not pub.matching_status.matching:
        assert time.monotonic() < deadline, "the recorder's subscriber never matched"
        time.sleep(0.01)
    return pub


def _note(proc: subprocess.Popen) -> str:
    """The recorder's next note on stderr."""
    assert proc.stderr is not None
    return proc.stderr.readline().strip()


def _state(t: int) -> bytes:
    return encode(
        Message("state", 0, t, body={"position": (1.0, 2.0), "velocity": (0, 0), "mode": "warmup"})
    )


def test_records_puts_and_liveliness_in_order_and_stops_on_sigterm(tmp_path: Path) -> None:
    out = tmp_path / "t1.mcap"
    with _recorder(out) as (proc, endpoint), _session(endpoint) as session:
        token = session.liveliness().declare_token(keys.alive(RUN, 0))
        # at connection time the token can reach the recorder after the first puts; wait
        assert _note(proc) == "dias-recorder: robot 0 up"
        pub = _publisher(session, f"dias/{RUN}/robot/0/state")
        for t in range(200):
            pub.put(_state(t))
        time.sleep(0.3)  # token changes travel apart from data and can overtake it
        token.undeclare()
        assert _note(proc) == "dias-recorder: robot 0 gone"
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=10)
        assert proc.returncode == 0, stderr
    assert stdout.strip() == f"recorded 202 messages on 2 topics to {out}"

    records = list(read_mcap(out))
    alive_key = keys.alive(RUN, 0)
    assert [(r[0], r[1], r[3]) for r in (records[0], records[-1])] == [
        (alive_key, b'{"alive": true}', "json"),
        (alive_key, b'{"alive": false}', "json"),
    ]
    states = records[1:-1]
    assert {(r[0], r[3]) for r in states} == {(f"dias/{RUN}/robot/0/state", "msgpack")}
    assert [decode(r[1]).t for r in states] == list(range(200))
    times = [r[2] for r in records]
    assert times == sorted(times)


def test_it_stops_by_itself_after_the_last_robot_leaves(tmp_path: Path) -> None:
    out = tmp_path / "done.mcap"
    with _recorder(out, "--grace", "0.2", "--quiet") as (proc, endpoint):
        with _session(endpoint) as session:
            token = session.liveliness().declare_token(keys.alive(RUN, 0))
            field = session.liveliness().declare_token(keys.alive(RUN, "field"))
            pub = _publisher(session, f"dias/{RUN}/robot/0/state")
            for t in range(5):
                pub.put(_state(t))
            time.sleep(0.1)
            assert proc.poll() is None
            token.undeclare()  # the field's token stays: only robots count
            stdout, stderr = proc.communicate(timeout=10)
            field.undeclare()
        assert proc.returncode == 0, stderr
    assert stderr == ""
    assert stdout.startswith("recorded ")
    kinds = [decode(r[1]).kind for r in read_mcap(out) if r[3] == "msgpack"]
    assert kinds == ["state"] * 5


def test_no_senders_traffic_kills_the_recorder_or_passes_its_caps(tmp_path: Path) -> None:
    """1 MB estimates beyond robot 1's 2 MB share of estimates and the recording's 3 MB, then
    12 000 one-byte puts on distinct valid keys under robot 1's prefix (100 000 once
    overflowed MCAP's 16-bit channel ids) and 500 on keys no robot publishes.  The recorder
    writes within every cap, says what it refused, and exits 0; robot 1's state, sent after
    its estimates' share is spent, is still written."""
    out = tmp_path / "flood.mcap"
    big = bytes(1_000_000)
    with _recorder(out, "--max-kind-mb", "2", "--max-mb", "3", "--quiet") as (proc, ep):
        with _session(ep) as session:
            pub = _publisher(session, f"dias/{RUN}/robot/1/estimate")

            def put(key: str, payload: bytes) -> None:  # none lost on a busy machine
                session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)

            for _ in range(3):
                pub.put(big)  # 2 written, then robot 1's share of estimates is spent
            put(f"dias/{RUN}/robot/1/state", b"x")  # another kind: written
            for _ in range(2):
                put(f"dias/{RUN}/robot/2/estimate", big)  # 1 written: 3 MB in all
            for to in range(12_000):
                put(f"dias/{RUN}/robot/1/consensus/{to}", b"x")
            for k in range(500):
                put(f"dias/{RUN}/robot/1/odd/{k}", b"x")
            time.sleep(2.0)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 0, stderr
    from dias.recorder import MAX_SENDER_CHANNELS as MAX

    records = list(read_mcap(out))
    topics = {r[0] for r in records}
    assert len(topics) == MAX + 3 and all(keys.is_topic(RUN, t) for t in topics)  # + 2 + state
    sizes = {who: sum(len(r[1]) for r in records if f"/robot/{who}/" in r[0]) for who in (1, 2)}
    assert sizes[1] <= 2 * 2**20 and sum(sizes.values()) <= 3 * 2**20
    assert sizes == {1: 2_000_000 + 1 + MAX, 2: 1_000_000}
    said = stdout.strip()
    assert "refused 1: over 2 MB of one kind from one sender" in said, said
    assert "refused 1: over 3 MB in all" in said, said
    assert f"refused {12_000 - MAX}: over {MAX} topics from one sender" in said, said
    assert "refused 500: not a key of the run" in said, said


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--run", "a/b"], "--run: run name"),
        (["--run", "ok", "--grace", "-1"], "--grace"),
        (["--run", "ok", "--listen", "nonsense"], "invalid Zenoh configuration"),
        (["--run", "ok", "--zenoh-config", "missing.json5"], "invalid Zenoh configuration"),
        (["--run", "ok", "--out", "{tmp}"], "is a directory"),
        (["--run", "ok", "--out", "{tmp}/file/x.mcap"], "cannot write"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys, argv, says) -> None:
    (tmp_path / "file").write_text("")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert recorder_main(argv) == 2
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    assert err.startswith("dias-recorder: error: ") and says in err
    assert err.count("\n") == 1
    assert not (tmp_path / "ok.mcap").exists()
