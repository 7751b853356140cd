"""The live view of a real swarm (deploy/local.sh --view: the recorder serves it) and of a
replayed recording (dias-view): a Foxglove WebSocket client written with ``websockets``
(tests/foxglove_client), and headless Chromium loading the page."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from browser import browser, chromium
from foxglove_client import successive_poses
from foxglove_reader import decode_viewer_channels

from swarm.ports import free_port

pytestmark = [pytest.mark.processes]

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parent.parent
ARTEFACTS = Path(os.environ.get("DIAS_TEST_ARTEFACTS", ROOT / "test-artefacts"))
RECORDING = ROOT / "tests" / "data" / "paper3-zenoh.view.mcap"
ENV = {**os.environ, "DIAS_BIN": str(BIN), "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}"}
STATUS = "JSON.stringify(Object.assign({}, document.getElementById('status').dataset))"


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """local.sh on paper3 trial 0 with --view, paced to 1 s an iteration so that a viewer
    sees it run (the 37 iterations outlast a headless Chromium's start beside two busy
    processes on 2 cores); the client and the browser watch it at the same time."""
    out = tmp_path_factory.mktemp("live")
    port = free_port()
    cmd = ["bash", str(ROOT / "deploy" / "local.sh"), "--set", "paper3", "--trial", "0"]
    proc = subprocess.Popen(
        [*cmd, "--view", str(port), "--period", "1.0", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    got: dict = {}
    failed: list[BaseException] = []

    def watch() -> None:
        try:
            got.update(successive_poses(f"ws://127.0.0.1:{port}/", 90, 10))
        except BaseException as e:  # reported by the test, with the run's logs
            failed.append(e)

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        yield {
            "port": port,
            "out": out,
            "proc": proc,
            "got": got,
            "watcher": watcher,
            "failed": failed,
        }
    finally:
        watcher.join(100)
        try:
            stdout, stderr = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, stderr = proc.communicate()
        assert proc.returncode == 0, stderr
        assert "all 3 sources found" in stdout


def _logs(out: Path) -> str:
    logs = sorted((out / "logs").glob("*.log"))
    return "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in logs)


def _longest_successive(iterations) -> list[int]:
    best: list[int] = []
    run: list[int] = []
    for t in sorted(iterations):
        run = [*run, t] if run and t == run[-1] + 1 else [t]
        best = max(best, run, key=len)
    return best


@pytest.mark.skipif(chromium() is None, reason="no Chromium (apt-get install chromium)")
@pytest.mark.browser
def test_the_page_in_headless_chromium_shows_the_robots(live) -> None:
    with browser() as page:
        page.goto(f"http://127.0.0.1:{live['port']}/")
        status = page.wait_for(
            STATUS, lambda v: v and '"robots":"3"' in v and '"iteration":"-1"' not in v, 90
        )
        # a few more iterations, so that the trails and cells are drawn
        page.wait_for(STATUS, lambda v: int(v.split('"iteration":"')[1].split('"')[0]) >= 8, 60)
        ARTEFACTS.mkdir(parents=True, exist_ok=True)
        shot = ARTEFACTS / "live-view.png"
        page.screenshot(shot)
        seen = json.loads(page.evaluate(STATUS))  # iteration and poses of one frame
    assert '"connected":"true"' in status
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 10_000
    # the page's own protobuf decoder read the poses the run scored
    live["proc"].wait(120)
    result = json.loads((live["out"] / "result.json").read_text())
    t = int(seen["iteration"])
    assert json.loads(seen["poses"]) == [tr[t + 1] for tr in result["trajectories"]]


def test_a_websocket_client_decodes_poses_of_10_successive_iterations(live) -> None:
    live["watcher"].join(100)
    got = live["got"]
    assert not live["failed"], f"the client failed: {live['failed'][0]!r}; {_logs(live['out'])}"
    run = _longest_successive(got)
    assert len(run) >= 10, f"{sorted(got)}; {_logs(live['out'])}"
    assert all(len(got[t]) == 3 for t in run)
    live["proc"].wait(120)  # then the poses seen live are those the run scored
    result = json.loads((live["out"] / "result.json").read_text())
    for t in run:
        assert got[t] == [tuple(tr[t + 1]) for tr in result["trajectories"]]


def test_dias_view_replays_a_recording_to_the_same_client(tmp_path) -> None:
    """...offering only the protocol's older name (foxglove.websocket.v1), which the front
    renames for the SDK's server."""
    port = free_port()
    proc = subprocess.Popen(
        [str(BIN / "dias-view"), str(RECORDING), "--port", str(port), "--speed", "2", "--exit"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        got = successive_poses(f"ws://127.0.0.1:{port}/", 30, 14, ["foxglove.websocket.v1"])
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert stdout.startswith(f"replayed 78 messages on 6 channels of {RECORDING}")
    _, recorded = decode_viewer_channels(RECORDING)
    expected = [[(p.position.x, p.position.y) for p in m.poses] for m in recorded["/poses"]]
    assert [got[t] for t in sorted(got)] == expected and sorted(got) == list(range(14))


def test_dias_view_refuses_bad_input_in_one_line(tmp_path) -> None:
    raw = tmp_path / "raw.mcap"
    shutil.copy(RECORDING, tmp_path / "copy.mcap")
    raw.write_bytes(b"not an mcap file")
    for argv, says in (
        ([str(tmp_path / "missing.mcap")], "cannot read"),
        ([str(raw)], "not a readable MCAP file"),
        (
            [str(tmp_path / "copy.mcap"), "--speed", "nan"],
            "argument --speed: must be a finite number",
        ),
        ([str(tmp_path / "copy.mcap"), "--port", "70000"], "PORT in 1-65535"),
    ):
        proc = subprocess.run(
            [str(BIN / "dias-view"), *argv], capture_output=True, text=True, timeout=30
        )
        assert proc.returncode == 2 and says in proc.stderr, (argv, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
