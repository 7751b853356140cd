"""dias-bench --scheduler: trials on a real Dask cluster (a ``dask scheduler`` and two
``dask worker`` processes, started here) give the records of ``--jobs 2``, and a worker
killed while it runs a trial loses and duplicates nothing."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from procs import BIN, ENV

distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed")

BENCH = [str(BIN / "dias-bench"), "--sets", "paper3", "--algorithms", "dias,greedybo"]
BENCH += ["--trials", "0-5", "--quiet", "--no-figure"]
TIMES = {"wall_s", "decision_ms_median"}
"""What a record measures of the machine, not of the run."""


def _records(out: Path) -> dict[str, dict]:
    lines = (out / "trials.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    by_key = {json.dumps(r["key"], sort_keys=True): r for r in records}
    assert len(by_key) == len(records), "a trial was recorded twice"
    return {k: {f: v for f, v in r.items() if f not in TIMES} for k, r in by_key.items()}


class Cluster:
    """A scheduler (its address in a scheduler file) and its workers, each a process."""

    def __init__(self, tmp: Path, workers: int) -> None:
        self.file = tmp / "scheduler.json"
        self.procs: list[subprocess.Popen] = []
        dask = str(BIN / "dask")
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self._start([dask, "scheduler", "--scheduler-file", str(self.file), "--port", "0",
                     "--no-dashboard", "--host", "127.0.0.1"], quiet)  # fmt: skip
        deadline = time.monotonic() + 60
        while not self.file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        for _ in range(workers):  # no nanny: a killed worker stays dead
            self._start([dask, "worker", "--scheduler-file", str(self.file), "--nthreads", "1",
                         "--no-nanny", "--no-dashboard", "--host", "127.0.0.1"], quiet)  # fmt: skip
        self.client = distributed.Client(scheduler_file=str(self.file), timeout=60)
        self.client.wait_for_workers(workers, timeout=120)

    def _start(self, cmd: list[str], quiet: dict) -> None:
        self.procs.append(subprocess.Popen(cmd, env=ENV, start_new_session=True, **quiet))

    def close(self) -> None:
        self.client.close()
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[Cluster]:
    c = Cluster(tmp_path, workers=2)
    try:
        yield c
    finally:
        c.close()


@pytest.fixture(scope="module")
def local_records(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    """The same trials with ``--jobs 2``: what the cluster must give."""
    out = tmp_path_factory.mktemp("jobs2")
    subprocess.run([*BENCH, "--jobs", "2", "--out", str(out)], env=ENV, check=True, timeout=600)
    return _records(out)


def test_a_two_worker_cluster_gives_the_records_of_two_local_jobs(
    cluster: Cluster, local_records: dict[str, dict], tmp_path: Path
) -> None:
    out = tmp_path / "dask"
    cmd = [*BENCH, "--scheduler", str(cluster.file), "--out", str(out)]
    subprocess.run(cmd, env=ENV, check=True, timeout=600)
    ran_on = cluster.client.run_on_scheduler(
        lambda dask_scheduler: sorted(
            {ts.processing_on.address for ts in dask_scheduler.tasks.values() if ts.processing_on}
        )
    )
    assert ran_on == []  # nothing left running
    got = _records(out)
    assert len(got) == 12 and got == local_records


def test_a_worker_killed_mid_trial_loses_and_duplicates_nothing(
    cluster: Cluster, local_records: dict[str, dict], tmp_path: Path
) -> None:
    out = tmp_path / "dask"
    bench = subprocess.Popen([*BENCH, "--scheduler", str(cluster.file), "--out", str(out)], env=ENV)
    try:
        pids = cluster.client.run(os.getpid)
        victim, task = None, None
        deadline = time.monotonic() + 300
        while victim is None and time.monotonic() < deadline:
            for worker, keys in cluster.client.processing().items():
                if keys and (out / "trials.jsonl").exists():  # mid-run: some are done
                    victim, task = worker, keys[0]
                    break
            time.sleep(0.05)
        assert victim is not None, "no worker was ever seen running a trial"
        os.kill(pids[victim], signal.SIGKILL)
        assert bench.wait(timeout=600) == 0
    finally:
        if bench.poll() is None:
            bench.kill()
    story = cluster.client.run_on_scheduler(
        lambda dask_scheduler, key: [tuple(s[1:3]) for s in dask_scheduler.story(key)], key=task
    )
    # premise: the trial the victim was running went back to be run again
    assert any(a == "processing" and b in ("released", "waiting", "no-worker") for a, b in story)
    assert len(cluster.client.scheduler_info()["workers"]) == 1  # and that worker is gone
    got = _records(out)
    assert len(got) == 12 and got == local_records
