"""The live view of a real swarm (deploy/local.sh --view: the recorder serves it) and of a
replayed recording (dias-view): a Foxglove WebSocket client written with ``websockets``
(tests/foxglove_client), and headless Chromium loading the page."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import threading
import time
import urllib.request
from pathlib import Path

import pytest
from browser import browser, chromium
from foxglove_client import successive_poses
from foxglove_reader import decode_viewer_channels
from paths import ROOT
from procs import BIN, ENV

from swarm.ports import free_port

pytestmark = [pytest.mark.processes]

ARTEFACTS = Path(os.environ.get("DIAS_TEST_ARTEFACTS", ROOT / "test-artefacts"))
RECORDING = ROOT / "tests" / "data" / "paper3-zenoh.view.mcap"
STATUS = "JSON.stringify(Object.assign({}, document.getElementById('status').dataset))"


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """local.sh on paper3 trial 0 with --view at its defaults: it waits for a viewer and
    paces the run to 4 iterations a second.  Headless Chromium opens the page after the
    run has started (when there is a Chromium), then a WebSocket client connects: both
    watch the same run."""
    out = tmp_path_factory.mktemp("live")
    port = free_port()
    cmd = ["bash", str(ROOT / "deploy" / "local.sh"), "--set", "paper3", "--trial", "0"]
    proc = subprocess.Popen(
        [*cmd, "--view", str(port), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    got: dict = {}
    failed: list[BaseException] = []

    def watch() -> None:
        try:
            got.update(successive_poses(f"ws://127.0.0.1:{port}/", 120, 10))
        except BaseException as e:  # reported by the test, with the run's logs
            failed.append(e)

    with contextlib.ExitStack() as stack:
        page = None
        if chromium() is not None:
            page = stack.enter_context(browser())
            _open_when_served(page, port, proc)
        watcher = threading.Thread(target=watch)
        watcher.start()
        try:
            yield {
                "port": port,
                "out": out,
                "proc": proc,
                "page": page,
                "got": got,
                "watcher": watcher,
                "failed": failed,
            }
        finally:
            watcher.join(130)
            try:
                stdout, stderr = proc.communicate(timeout=120)
            except subprocess.TimeoutExpired:
                proc.kill()
                stdout, stderr = proc.communicate()
            assert proc.returncode == 0, stderr
            assert "all 3 sources found" in stdout
            assert "Error" not in stderr, stderr  # an ordinary close is no error


def _open_when_served(page, port: int, proc: subprocess.Popen) -> None:
    """Load the page once local.sh's recorder serves it (the run waits for a viewer)."""
    deadline = time.monotonic() + 60
    while True:
        assert proc.poll() is None, "local.sh ended before it served the view"
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2):
                break
        except OSError:
            assert time.monotonic() < deadline, "the view was never served"
            time.sleep(0.2)
    page.goto(f"http://127.0.0.1:{port}/")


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
def test_the_page_in_headless_chromium_shows_10_successive_iterations(live) -> None:
    page = live["page"]
    page.wait_for(STATUS, lambda v: v and '"state":"running"' in v, 120)
    running = json.loads(page.evaluate(STATUS))  # iteration and poses of one frame
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTEFACTS / "live-view.png"
    page.wait_for(STATUS, lambda v: int(json.loads(v)["iteration"]) >= 12, 120)
    page.screenshot(shot)  # docs/img/view-page.png is such a screenshot
    status = page.wait_for(STATUS, lambda v: '"state":"finished"' in v, 120)
    seen = json.loads(json.loads(status)["seen"])
    assert len(_longest_successive(seen)) >= 10, seen
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 10_000
    # the page's own protobuf decoder read the poses the run scored, and its counts agree
    live["proc"].wait(120)
    result = json.loads((live["out"] / "result.json").read_text())
    k = int(running["iteration"])
    assert json.loads(running["poses"]) == [tr[k] for tr in result["trajectories"]]
    text = page.evaluate("document.getElementById('status').textContent")
    assert text == f"finished after {result['iterations_run']} iterations · 3 of 3 sources found"


def test_a_websocket_client_decodes_poses_of_10_successive_iterations(live) -> None:
    live["watcher"].join(130)
    got = live["got"]
    assert not live["failed"], f"the client failed: {live['failed'][0]!r}; {_logs(live['out'])}"
    run = _longest_successive(got)
    assert len(run) >= 10, f"{sorted(got)}; {_logs(live['out'])}"
    assert all(len(got[k]) == 3 for k in run)
    live["proc"].wait(120)  # then the poses seen live are those the run scored
    result = json.loads((live["out"] / "result.json").read_text())
    for k in run:  # iteration k: the position after k iterations
        assert got[k] == [tuple(tr[k]) for tr in result["trajectories"]]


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
