"""dias-echo: a secure live run's messages and its recording's, as the same JSON lines."""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

import pytest
from procs import BIN, ENV, LOCAL_SH

from dias.echo import main as echo_main
from swarm.ports import free_ports

pytestmark = [pytest.mark.processes]


def test_a_secure_live_run_and_its_recording_echo_the_same_state_messages(
    tmp_path: Path, capsys
) -> None:
    certs = tmp_path / "certs"
    subprocess.run([str(BIN / "dias-certs"), str(certs), "--robots", "3"], check=True, timeout=60)
    (port,) = free_ports(1)
    run, out = "echoed", tmp_path / "run"
    watch = ["--run", run, "--connect", f"tls/127.0.0.1:{port}", "--certs", str(certs)]
    echo = subprocess.Popen(
        [str(BIN / "dias-echo"), *watch, "--kind", "state"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
    )  # fmt: skip
    try:
        local = subprocess.run(
            ["bash", str(LOCAL_SH), "--set", "paper3", "--trial", "0", "--run", run,
             "--port", str(port), "--certs", str(certs), "--period", "0.2", "--out", str(out),
             "--quiet"],
            capture_output=True, text=True, timeout=240, env=ENV,
        )  # fmt: skip
        assert local.returncode == 0, local.stderr
    finally:
        echo.send_signal(signal.SIGTERM)
        said, err = echo.communicate(timeout=30)
    assert echo.returncode == 0, err
    heard = [json.loads(x) for x in said.splitlines()]
    assert echo_main([str(out / "run.mcap"), "--kind", "state"]) == 0
    recorded = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    result = json.loads((out / "result.json").read_text())
    # the premise: it heard the run live, most of it (it may join a few iterations late)
    assert len(heard) >= 10 * 3 and {m["kind"] for m in heard} == {"state"}, err
    assert len(recorded) == 3 * result["iterations_run"]
    by_key = {(m["from"], m["t"]): m for m in recorded}
    assert all(by_key[(m["from"], m["t"])] == m for m in heard)
    assert by_key[(0, 0)]["body"]["position"] == result["trajectories"][0][0]


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--count", "0"], "argument --count"),
        (["--iteration", "5-2"], "argument --iteration"),
        (["--robot", "x"], "argument --robot"),
        ([], "give a recording, or --run NAME"),
        (["/no/such.mcap"], "no such file"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv: list[str], says: str, capsys) -> None:
    assert echo_main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err, err
