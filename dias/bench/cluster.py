"""Trials on a Dask distributed cluster: ``dias-bench --scheduler ADDRESS`` (and
``dias-study``).

The cluster runs the same worker function as the local pool; this process stays the
only writer of ``trials.jsonl`` and the progress bar, so resume works as with
``--jobs``.  A worker that dies has its trials run again by the scheduler (Dask
reschedules the tasks of a lost worker); each trial's result is taken once, whichever
run delivered it, so none is lost and none counted twice.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dias.bench.tasks import Task
from swarm.cliutil import UsageError, version

CONNECT_S = 30.0
"""How long to wait for the scheduler before giving up with a one-line error."""


def _worker_version() -> str:
    from swarm.cliutil import version

    return version()


def connect(address: str):
    """A client of the scheduler at ``address`` (``tcp://host:port``, or a scheduler file
    as ``dask scheduler --scheduler-file`` writes), whose every worker runs this dias."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise UsageError(
            "--scheduler needs Dask: pip install 'dias[cluster]' (dask[distributed])"
        ) from None
    file = Path(address)
    try:
        if file.is_file():
            client = Client(scheduler_file=str(file), timeout=CONNECT_S)
        else:
            client = Client(address, timeout=CONNECT_S)
    except (OSError, TimeoutError, ValueError) as e:
        raise UsageError(f"--scheduler {address}: cannot reach the scheduler ({e})") from None
    ours = version()
    theirs = client.run(_worker_version)
    other = {w: v for w, v in theirs.items() if v != ours}
    if other:
        client.close()
        w, v = next(iter(other.items()))
        raise UsageError(
            f"--scheduler {address}: worker {w} runs dias {v}, this is {ours}; "
            "every worker must run the same dias"
        )
    return client


def run_on_cluster(
    todo: list[Task],
    address: str,
    run_one: Callable[[Task], dict[str, Any]],
    record: Callable[[dict[str, Any]], None],
    advance: Callable[[], None],
) -> list[tuple[Task, BaseException]]:
    """Run ``todo`` on the cluster, largest first; ``record`` each result once as it
    arrives and ``advance`` the progress; return the failures.  Ctrl-C cancels what is
    left on the cluster."""
    from dask.distributed import as_completed

    client = connect(address)
    failures: list[tuple[Task, BaseException]] = []
    futures = {}
    try:
        for task in todo:
            key = "dias-trial-" + hashlib.sha256(task.key.encode()).hexdigest()[:24]
            fut = client.submit(run_one, task, key=key, priority=int(task.expected))
            futures[fut] = task
        taken: set[str] = set()
        for fut in as_completed(futures):
            task = futures[fut]
            if task.key in taken:
                continue
            taken.add(task.key)
            try:
                rec = fut.result()
            except Exception as e:  # the trial's own error, or its workers kept dying
                failures.append((task, e))
            else:
                record(rec)
            advance()
    except KeyboardInterrupt:
        client.cancel(list(futures))
        raise
    finally:
        client.close()
    return failures
