"""How the tests start the project's commands, as a user would: from the venv's bin folder,
and deploy/local.sh with DIAS_BIN pointing there."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from paths import ROOT

BIN = Path(sys.executable).parent
LOCAL_SH = ROOT / "deploy" / "local.sh"
ENV = {**os.environ, "DIAS_BIN": str(BIN), "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}"}


def local_cmd(*args: str) -> list[str]:
    """deploy/local.sh on paper3 trial 0 with ``args``."""
    return ["bash", str(LOCAL_SH), "--set", "paper3", "--trial", "0", *args]
