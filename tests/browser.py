"""Headless Chromium driven over the DevTools protocol: load a page, wait for what it shows
in its DOM, and take a screenshot.  Used by the browser test and by bench/screenshots.py."""

from __future__ import annotations

import base64
import contextlib
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from websockets.sync.client import ClientConnection, connect

from swarm.ports import free_port


def chromium() -> str | None:
    """The Chromium binary (Debian's package), or None."""
    return next(
        (p for n in ("chromium", "chromium-browser", "google-chrome") if (p := shutil.which(n))),
        None,
    )


@contextlib.contextmanager
def browser(width: int = 1120, height: int = 800) -> Iterator[Page]:
    """A headless Chromium with one blank page, ended on exit."""
    binary = chromium()
    assert binary is not None, "no chromium on PATH"
    port = free_port()
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.Popen(
            [
                binary,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--no-first-run",
                f"--user-data-dir={profile}",
                f"--remote-debugging-port={port}",
                f"--window-size={width},{height}",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,  # its renderers too, so that all go before the profile
        )
        try:
            with connect(_page_socket(port, proc), max_size=64 * 2**20) as ws:
                yield Page(ws)
        finally:
            _end_group(proc)


def _end_group(proc: subprocess.Popen) -> None:
    """Chromium and every child of it (a renderer still writing the profile made the
    profile's removal fail), SIGTERM then SIGKILL; at most 2 s for the children to go."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(10)
    deadline = time.monotonic() + 2
    with contextlib.suppress(ProcessLookupError):
        while time.monotonic() < deadline:
            os.killpg(proc.pid, signal.SIGKILL)
            time.sleep(0.05)
    proc.kill()
    proc.wait()


def _page_socket(port: int, proc: subprocess.Popen) -> str:
    deadline = time.monotonic() + 30
    while True:
        assert proc.poll() is None, "chromium exited"
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=2) as r:
                pages = [t for t in json.load(r) if t["type"] == "page"]
            if pages:
                return pages[0]["webSocketDebuggerUrl"]
        except OSError:
            pass
        assert time.monotonic() < deadline, "chromium's DevTools never answered"
        time.sleep(0.2)


class Page:
    """One tab: navigate, evaluate, screenshot."""

    def __init__(self, ws: ClientConnection) -> None:
        self._ws = ws
        self._id = 0

    def _call(self, method: str, **params: Any) -> dict:
        self._id += 1
        self._ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            reply = json.loads(self._ws.recv(timeout=30))
            if reply.get("id") == self._id:
                assert "error" not in reply, reply["error"]
                return reply["result"]

    def goto(self, url: str) -> None:
        self._call("Page.navigate", url=url)

    def evaluate(self, expression: str) -> Any:
        return self._call("Runtime.evaluate", expression=expression, returnByValue=True)[
            "result"
        ].get("value")

    def wait_for(self, expression: str, ok: Callable[[Any], bool], timeout: float) -> Any:
        """Evaluate ``expression`` until ``ok`` holds for its value; returns the value."""
        deadline = time.monotonic() + timeout
        while True:
            value = self.evaluate(expression)
            if ok(value):
                return value
            assert time.monotonic() < deadline, f"{expression} stayed {value!r}"
            time.sleep(0.2)

    def screenshot(self, path: Path) -> None:
        data = self._call("Page.captureScreenshot", format="png")["data"]
        path.write_bytes(base64.b64decode(data))
