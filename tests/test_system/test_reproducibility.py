"""One machine, one answer: a run is a pure function of its inputs in any fresh process,
whatever the BLAS thread count, the memory layout or the load (docs/reproducibility.md)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from paths import ROOT

MAP = ROOT / "tests" / "data" / "varied-widths.json"
CONDITIONS = (  # (BLAS threads, glibc's MALLOC_PERTURB_: what fresh heap memory holds)
    ("1", "0"),
    ("2", "170"),
    ("1", "85"),
)


@pytest.mark.processes
def test_a_varied_width_run_is_the_same_in_every_fresh_process(tmp_path: Path) -> None:
    """dias_plus on a map of widths 0.48-1.56 for 120 iterations, in three processes at once
    (so each runs beside a CPU-bound neighbour on 2 cores) with 1 or 2 BLAS threads and
    differently filled heaps: the same trajectories, modes and finds, bit for bit.  With
    scipy's MINPACK in the source fit this run parted at iteration 104 in one of four
    processes (docs/reproducibility.md)."""
    procs = []
    for k, (threads, perturb) in enumerate(CONDITIONS):
        env = {**os.environ, "OPENBLAS_NUM_THREADS": threads, "MALLOC_PERTURB_": perturb}
        argv = ["--scenario", str(MAP), "--policy", "dias_plus", "--max-iters", "120"]
        argv += ["--out", str(tmp_path / str(k)), "--no-figure", "--quiet"]
        code = f"import sys; from dias.cli import sim_main; sys.exit(sim_main({argv!r}))"
        procs.append(subprocess.Popen([sys.executable, "-c", code], env=env, cwd=tmp_path))
    assert [p.wait(timeout=600) for p in procs] == [0] * len(procs)
    runs = [json.loads((tmp_path / str(k) / "result.json").read_text()) for k in range(3)]
    # the premise: a long run that seeks (before the fix it parted at iteration 104)
    assert runs[0]["iterations_run"] > 90 and any("seeking" in m for m in runs[0]["modes"])
    for other in runs[1:]:
        for key in ("iterations", "trajectories", "modes", "targets", "sources", "wrmse"):
            assert other[key] == runs[0][key], key
