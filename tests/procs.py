"""How the tests start the project's commands, as a user would: from the venv's bin folder,
and deploy/local.sh with DIAS_BIN pointing there."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from paths import ROOT

BIN = Path(sys.executable).parent
LOCAL_SH = ROOT / "deploy" / "local.sh"
ENV = {**os.environ, "DIAS_BIN": str(BIN), "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}"}


def local_cmd(*args: str) -> list[str]:
    """deploy/local.sh on paper3 trial 0 with ``args``."""
    return ["bash", str(LOCAL_SH), "--set", "paper3", "--trial", "0", *args]


def make_certs(folder: Path, *args: str) -> Path:
    """``dias-certs FOLDER --robots 3 ARGS``: a CA and the identities of a 3-robot run."""
    cmd = [str(BIN / "dias-certs"), str(folder), "--robots", "3", *args]
    subprocess.run(cmd, check=True, capture_output=True, timeout=60)
    return folder


def run_file(tmp: Path, run: str, body: str, certs: Path | None = None) -> Path:
    """TMP/run.toml: run ``run`` of paper3 trial 0, writing to TMP/out (with ``certs``),
    then ``body``: its other tables."""
    head = f'run = "{run}"\nout = "{tmp / "out"}"\n'
    head += "" if certs is None else f'certs = "{certs}"\n'
    path = tmp / "run.toml"
    path.write_text(f'{head}[scenario]\nset = "paper3"\ntrial = 0\n{body}')
    return path
