"""Golden runs: what a run must keep on any machine, and the tolerance it is held to.

The promise (docs/reproducibility.md): on one machine a run is bit-identical; across
machines, where BLAS kernels differ in the last bits and the difference grows along the
path, a golden run keeps its iterations, its finds and every robot's mode at every
iteration, and every position within ``TOLERANCE_M``.  Each file records the platform it
was made on, so a failure names both machines.

``python tests/golden.py`` rewrites the files from the current code on this machine.
"""

from __future__ import annotations

import json
import platform
import sys
from pathlib import Path

import numpy as np
from paths import ROOT, TESTS

DIR = TESTS / "golden"
TOLERANCE_M = 1e-3
"""1 mm: far below what a robot can localise, and 250 times the drift measured between two
CPUs on the 37-iteration DIAS run (4.0e-6 m, an AMD EPYC against the machine it was made
on); a real change of behaviour moves a path by centimetres or more."""

RUNS = (
    ("dias", "paper3", 0, 0),
    ("greedybo", "paper3", 1, 0),
    ("dias_plus", "paper3", 0, 0),
)
"""(policy, set, trial, seed): short runs, so that drift stays far inside the tolerance."""


def path_of(policy: str, set_name: str, trial: int, seed: int) -> Path:
    return DIR / f"{policy}-{set_name}-trial{trial}-seed{seed}.json"


def machine() -> dict:
    """The platform a golden file was made on: CPU, BLAS kernel and library versions."""
    import numpy
    import osqp
    import scipy
    import sklearn
    from threadpoolctl import threadpool_info

    blas = [
        f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}"
        for i in threadpool_info()
        if i.get("user_api") == "blas"
    ]
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "blas": sorted(set(blas)),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "scikit-learn": sklearn.__version__,
        "osqp": osqp.__version__,
        "system": f"{platform.system()} {platform.release()}",
    }


def run(policy: str, set_name: str, trial: int, seed: int, **params: object) -> dict:
    """The run as dias-sim does it (BLAS on one thread), ``params`` as the policy's -p."""
    from dias.sim import simulate
    from fieldsim import paper_trial

    overrides = [(name, str(value)) for name, value in params.items()]
    return simulate(
        paper_trial(set_name, trial), policy=policy, seed=seed, max_iters=300, params=overrides
    )


def kept(result: dict) -> dict:
    """What a golden file holds of a result."""
    return {
        "iterations": result["iterations"],
        "all_found": result["all_found"],
        "found_at": [s["found_at"] for s in result["sources"]],
        "modes": result["modes"],
        "trajectories": result["trajectories"],
    }


def differences(result: dict, golden: dict, tolerance: float = TOLERANCE_M) -> list[str]:
    """How ``result`` departs from ``golden``, one line each; empty when it keeps it."""
    ours, out = kept(result), []
    for key in ("iterations", "all_found", "found_at"):
        if ours[key] != golden[key]:
            out.append(f"{key}: {ours[key]} against the golden {golden[key]}")
    for robot, (a, b) in enumerate(zip(ours["modes"], golden["modes"], strict=True)):
        flips = [t for t, (x, y) in enumerate(zip(a, b, strict=False)) if x != y]
        if flips or len(a) != len(b):
            at = flips[0] if flips else min(len(a), len(b))
            out.append(f"robot {robot}'s mode first differs in iteration {at + 1}")
    for robot, (a, b) in enumerate(zip(ours["trajectories"], golden["trajectories"], strict=True)):
        n = min(len(a), len(b))
        gap = np.abs(np.asarray(a[:n], float) - np.asarray(b[:n], float)).max(axis=1)
        if (gap > tolerance).any():
            at = int(np.argmax(gap > tolerance))
            out.append(
                f"robot {robot}'s position differs by {gap.max():.3g} m (first by more than "
                f"{tolerance:g} m at iteration {at})"
            )
    return out


def write_all() -> None:
    """Rewrite every golden file from the current code, on this machine."""
    import subprocess

    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT
    ).stdout.strip()
    for spec in RUNS:
        policy, set_name, trial, seed = spec
        golden = {
            "provenance": f"python tests/golden.py at commit {commit or 'unknown'}",
            "made_on": machine(),
            "tolerance_m": TOLERANCE_M,
            "policy": policy,
            "scenario": f"{set_name}/trial{trial:02d}",
            "seed": seed,
            **kept(run(*spec)),
        }
        path = path_of(*spec)
        path.write_text(json.dumps(golden, indent=None, separators=(",", ":")) + "\n")
        print(f"wrote {path.relative_to(ROOT)}: {golden['iterations']} iterations")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    write_all()
