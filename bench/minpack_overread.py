"""Probe: does scipy's MINPACK Levenberg-Marquardt read past the end of its Jacobian?

``python bench/minpack_overread.py`` runs ``least_squares(method="lm")`` on a 6 x 3 linear
problem whose third column is the first plus 1e-9 noise (nearly dependent columns), under
valgrind's memcheck, and prints each invalid read inside scipy's ``_minpack`` with the
block it overran.  With scipy 1.17.1 it prints one read of 8 bytes just after the 144-byte
block (6 x 3 doubles) that ``minpack_lmder`` allocated for the Jacobian, made in ``enorm``
called from ``qrfac``: the step then depends on whatever lies next on the heap, which is
why dias_plus's source fit (agent/estimate/mixture.py) used to give different runs in
different processes (docs/reproducibility.md).  Needs valgrind (``apt-get install
valgrind``); ``--inner`` runs the problem alone.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys


def problem() -> None:
    import numpy as np
    from scipy.optimize import least_squares

    rng = np.random.default_rng(0)
    a = rng.standard_normal((6, 3))
    a[:, 2] = a[:, 0] + 1e-9 * rng.standard_normal(6)
    b = rng.standard_normal(6)
    fit = least_squares(lambda x: a @ x - b, np.zeros(3), jac=lambda x: a, method="lm")
    print("x =", fit.x)


def main() -> int:
    if "--inner" in sys.argv:
        problem()
        return 0
    if shutil.which("valgrind") is None:
        print("minpack_overread: needs valgrind (apt-get install valgrind)", file=sys.stderr)
        return 2
    env = {**os.environ, "PYTHONMALLOC": "malloc", "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run(
        ["valgrind", "--error-limit=no", sys.executable, __file__, "--inner"],
        capture_output=True, text=True, env=env, timeout=600,
    )  # fmt: skip
    reports = proc.stderr.split("\n==")
    hits = 0
    for i, line in enumerate(reports):
        if "Invalid read" not in line:
            continue
        block = "\n".join(reports[i : i + 40])
        if "_minpack" not in block.split("Address", 1)[0]:
            continue
        hits += 1
        where = re.findall(r"by 0x\w+: (\w+) \(in [^)]*_minpack", block)
        at = re.search(r"at 0x\w+: (\w+)", block)
        address = re.search(r"Address 0x\w+ is (.*)", block)
        print(
            f"invalid read in {at.group(1) if at else '?'} <- {' <- '.join(where[:3])}: "
            f"{address.group(1) if address else '?'}"
        )
    print(f"{hits} invalid read(s) inside scipy's _minpack")
    return 0


if __name__ == "__main__":
    sys.exit(main())
