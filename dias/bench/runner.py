"""Running trials: in this process, a pool of workers or a Dask cluster
(dias.bench.cluster), largest first, each record written as it finishes; Ctrl-C stops
the workers and keeps what finished."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import sys
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from agent.settings import Settings
from dias.bench.tasks import PROG, Task
from dias.result import json_safe


def run_one(task: Task) -> dict[str, Any]:
    """Run one trial (in a worker) and return its record line."""
    if task.runtime == "zenoh":
        from dias.bench.over_zenoh import run_over_zenoh

        result = run_over_zenoh(task)
    else:
        from dias.sim import simulate

        result = simulate(
            task.scenario,
            policy=task.algorithm,
            settings=Settings().with_overrides(task.settings),
            params=task.params,
            seed=task.seed,
            max_iters=task.max_iters,
            loss=task.loss,
        )
    found = sum(s["found_at"] is not None for s in result["sources"])
    return json_safe(
        {
            "key": json.loads(task.key),
            "algorithm": task.algorithm,
            "set": task.set,
            "trial": task.trial,
            "scenario": task.scenario.name,
            "seed": task.seed,
            "max_iters": task.max_iters,
            "runtime": task.runtime,
            "settings": json.loads(task.key)["settings"],
            "iterations": result["iterations"],
            "all_found": result["all_found"],
            "found": found,
            "n_sources": len(result["sources"]),
            "iterations_run": result["iterations_run"],
            "found_rule": result["found_rule"],
            "decision_ms_median": result["decision_ms_median"],
            "stop": result["stop"],
            "declarations": result.get("declarations"),  # confirm=measured: scored by place
            "wall_s": result["timing"]["wall_s"],
            "wrmse": result["wrmse"],
            "loss": result["loss"],
            "consensus": result["consensus"],
            "traffic": result["traffic"],
        }
    )


def _worker_init() -> None:
    """Workers leave Ctrl-C to the parent, which stops them: no traceback per worker."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class Interrupted(Exception):
    """Ctrl-C during the runs; the pool has been stopped."""


def run_tasks(
    todo: list[Task], jobs: int, sink, quiet: bool, prog: str = PROG, scheduler: str | None = None
) -> tuple[int, list[tuple[Task, BaseException]]]:
    """Run ``todo`` (largest first) on ``jobs`` local workers, or on the Dask cluster
    whose scheduler is at ``scheduler``, writing each record to ``sink`` as it finishes;
    return the number done and the failures."""
    from tqdm import tqdm

    todo = sorted(todo, key=lambda t: -t.expected)
    failures: list[tuple[Task, BaseException]] = []
    done = 0

    def record(rec: dict[str, Any]) -> None:
        nonlocal done
        sink.write(json.dumps(rec, allow_nan=False) + "\n")
        sink.flush()
        os.fsync(sink.fileno())
        done += 1

    pool = None
    if jobs > 1 and len(todo) > 1 and scheduler is None:
        pool = ProcessPoolExecutor(
            min(jobs, len(todo)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init,
        )
    bar = tqdm(
        total=len(todo), desc=prog, unit="trial", file=sys.stderr, disable=quiet, smoothing=0.1
    )
    try:
        if scheduler is not None:
            from dias.bench.cluster import run_on_cluster

            failures = run_on_cluster(todo, scheduler, run_one, record, bar.update)
        elif pool is None:
            for task in todo:
                try:
                    rec = run_one(task)
                except Exception as e:
                    failures.append((task, e))
                else:
                    record(rec)
                bar.update()
        else:
            pending: dict[Future, Task] = {pool.submit(run_one, t): t for t in todo}
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    task = pending.pop(fut)
                    try:
                        rec = fut.result()
                    except Exception as e:
                        failures.append((task, e))
                    else:
                        record(rec)
                    bar.update()
            pool.shutdown()
    except KeyboardInterrupt:
        if pool is not None:
            _stop(pool)
        raise Interrupted() from None
    finally:
        bar.close()
    return done, failures


def _stop(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the workers now (their trials are lost)."""
    procs = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=5)
