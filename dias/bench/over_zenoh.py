"""A benchmark trial run over Zenoh: one process per robot, started by ``deploy/local.sh``.

The trial's scenario is written to a file and handed to ``local.sh`` with the trial's
policy, settings, seed and loss rules, so it is the same run as the in-process one; its
result is read back from the ``result.json`` that ``dias-report`` scores from the recording.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

from swarm.cliutil import UsageError
from swarm.link.loss import LossModel

LOCAL_SH = Path(__file__).resolve().parents[2] / "deploy" / "local.sh"
TRIAL_TIMEOUT_S = 3600.0
"""A trial over processes taking longer than this is killed and counted as failed."""


def check_available() -> None:
    """Refuse ``--runtime zenoh`` up front when local.sh (the source tree's) or bash is missing."""
    if not LOCAL_SH.is_file() or shutil.which("bash") is None:
        raise UsageError(
            f"--runtime zenoh needs bash and {LOCAL_SH} (a source checkout of dias, "
            "installed with pip install -e .)"
        )


def loss_options(loss: LossModel) -> list[str]:
    """The ``--loss...`` options that make ``loss`` again."""
    argv = ["--loss", repr(loss.p), "--loss-seed", str(loss.seed)]
    argv += ["--loss-kinds", ",".join(sorted(loss.kinds))]
    if loss.burst is not None:
        argv += ["--loss-burst", ",".join(map(repr, loss.burst))]
    if loss.outage is not None:
        argv += ["--loss-outage", ",".join(map(str, loss.outage))]
    return argv


def run_over_zenoh(task: Any) -> dict[str, Any]:
    """Run ``task`` (a dias.bench.tasks.Task) with ``local.sh`` and return its result."""
    with tempfile.TemporaryDirectory(prefix="dias-trial-") as tmp:
        scenario = Path(tmp) / "scenario.json"
        scenario.write_text(json.dumps(task.scenario.to_dict(), allow_nan=False), "utf-8")
        out = Path(tmp) / "out"
        argv = ["bash", str(LOCAL_SH), "--scenario", str(scenario), "--policy", task.algorithm]
        argv += ["--seed", str(task.seed), "--max-iters", str(task.max_iters)]
        for name, raw in (*task.settings, *task.params):
            argv += ["-p", f"{name}={raw}"]
        argv += [*loss_options(task.loss), "--out", str(out), "--quiet"]
        env = {**os.environ, "DIAS_BIN": os.environ.get("DIAS_BIN", _bin_dir())}
        try:
            done = subprocess.run(
                argv, capture_output=True, text=True, timeout=TRIAL_TIMEOUT_S, env=env
            )
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"local.sh did not finish within {TRIAL_TIMEOUT_S:g} s") from None
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or [f"exit {done.returncode}"])[-1]
            raise RuntimeError(f"local.sh failed: {last}")
        return json.loads((out / "result.json").read_text("utf-8"))


def _bin_dir() -> str:
    """Where this interpreter's dias-* commands are (the venv's bin)."""
    import sys

    return str(Path(sys.executable).parent)
