"""The viewer's screenshots in docs/img/, made from a real run, in headless Chromium.

    python bench/screenshots.py              # writes docs/img/view-page.png, view-foxglove.png
    python bench/screenshots.py --out /tmp/shots

1. ``deploy/local.sh --view`` runs paper3 trial 0 (paced, 0.3 s an iteration) and the page
   at http://127.0.0.1:PORT/ is captured near the end of the run: ``view-page.png``.
2. ``dias-view`` replays that run's recording, and Foxglove Studio 1.48, the last
   open-source release (``@foxglove/studio-base`` on npm, MPL-2.0, with React 18), hosted
   by bench/foxglove_studio/, connects to it over the Foxglove WebSocket protocol and is
   captured once the run's last log line is in: ``view-foxglove.png``.  The packages are
   fetched with ``npm pack`` into ``--cache`` (never into the repository).  It also prints
   how many messages Foxglove counted on each channel: what Foxglove itself decoded.

Needs Chromium (Debian's ``chromium``) and npm.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import http.server
import os
import re
import subprocess
import sys
import tarfile
import tempfile
import threading
from pathlib import Path

from swarm.ports import free_port

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))  # the DevTools driver the browser test uses
from browser import browser, chromium  # noqa: E402

BIN = Path(sys.executable).parent
PACKAGES = {
    "studio-base": "@foxglove/studio-base@1.48.0",
    "react": "react@18.2.0",
    "react-dom": "react-dom@18.2.0",
}
ITERATION = "document.getElementById('status').dataset.iteration"


def fetch_studio(cache: Path) -> Path:
    """Foxglove Studio 1.48 and React, unpacked under ``cache`` (fetched once)."""
    for name, spec in PACKAGES.items():
        if (cache / name / "package.json").exists():
            continue
        cache.mkdir(parents=True, exist_ok=True)
        tgz = subprocess.run(
            ["npm", "pack", spec, "--silent"],
            cwd=cache,
            check=True,
            capture_output=True,
            text=True,
        ).stdout.split()[-1]
        with tarfile.open(cache / tgz) as t, tempfile.TemporaryDirectory(dir=cache) as tmp:
            t.extractall(tmp, filter="data")
            (Path(tmp) / "package").rename(cache / name)
        (cache / tgz).unlink()
    for page in ("index.html", "layout.js"):
        (cache / page).write_bytes((ROOT / "bench" / "foxglove_studio" / page).read_bytes())
    return cache


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:
        pass


@contextlib.contextmanager
def serve(folder: Path):
    """A static HTTP server for ``folder`` on a free loopback port; yields the port."""
    handler = functools.partial(_Quiet, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        yield server.server_address[1]
    finally:
        server.shutdown()


def page_shot(run_dir: Path, out: Path) -> None:
    port = free_port()
    cmd = ["bash", str(ROOT / "deploy" / "local.sh"), "--set", "paper3", "--trial", "0"]
    env = {**os.environ, "DIAS_BIN": str(BIN)}
    proc = subprocess.Popen(
        [*cmd, "--view", str(port), "--period", "0.3", "--out", str(run_dir), "--quiet"],
        env=env,
        stdout=subprocess.PIPE,
        text=True,
    )
    with browser(1180, 900) as page:
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for(ITERATION, lambda v: v is not None and int(v) >= 34, 120)
        page.screenshot(out)
    print(f"wrote {out}; the run: {proc.communicate(timeout=120)[0].strip()}")


def foxglove_shot(recording: Path, cache: Path, out: Path) -> None:
    port = free_port()
    view = subprocess.Popen(
        [str(BIN / "dias-view"), str(recording), "--port", str(port), "--quiet"]
    )
    try:
        with serve(fetch_studio(cache)) as http_port, browser(1400, 900) as page:
            ds = f"ds=foxglove-websocket&ds.url=ws://127.0.0.1:{port}/"
            page.goto(f"http://127.0.0.1:{http_port}/index.html?{ds}")
            page.wait_for("document.body.innerText.includes('stops after')", bool, 90)
            page.evaluate(
                "document.querySelectorAll('.MuiTooltip-popper').forEach(e => e.remove())"
            )
            page.screenshot(out)
            topics = page.evaluate("document.body.innerText")
    finally:
        view.terminate()
        view.wait(10)
    counts = re.findall(r"(/\w+)\n(foxglove\.\w+|dias\.\w+)\n(\d+|—)", topics)
    print(
        f"wrote {out}; Foxglove Studio counted: "
        + ", ".join(f"{t} ({s}) {n}" for t, s, n in counts)
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img")
    ap.add_argument(
        "--cache", type=Path, default=Path.home() / ".cache" / "dias" / "foxglove-studio-1.48"
    )
    a = ap.parse_args()
    if chromium() is None:
        sys.exit("screenshots.py: needs Chromium (apt-get install chromium)")
    a.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        page_shot(Path(tmp), a.out / "view-page.png")
        foxglove_shot(Path(tmp) / "run.mcap", a.cache, a.out / "view-foxglove.png")


if __name__ == "__main__":
    main()
