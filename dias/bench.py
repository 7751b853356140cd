"""``dias-bench``: Table I and Fig. 2 of the paper, for any algorithms, sets and trials.

Every finished trial is appended to ``OUT/trials.jsonl`` at once, under a key of its
inputs, so that an interrupted or extended benchmark reruns only what is missing; the
table and the figure are then made from every line whose key the current inputs ask for.
Exit status: 0 when the benchmark completed, 1 when some trials failed to run, 2 for bad
input, 130 when interrupted (what finished is kept).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import os
import re
import shlex
import signal
import statistics
import sys
import textwrap
from collections.abc import Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agent.cli_args import SETTING_NAMES
from agent.settings import DEFAULT_MAX_ITERS, Settings
from dias.result import json_safe
from fieldsim import PAPER_SETS, Scenario, ScenarioError, n_trials, paper_trial
from fieldsim.paper import authors_results
from swarm.cliutil import OneLineParser, UsageError, make_out_dir, run_tool

PROG = "dias-bench"
TRIALS_FILE = "trials.jsonl"
QUICK_TRIALS = 3
QUICK_MAX_ITERS = 300
DEFAULT_TRIALS = 30

DISPLAY = {
    "dias": "DIAS",
    "dias_gmes": "DIAS_GMES",
    "doss": "DoSS",
    "gmes": "GMES",
    "greedybo": "GreedyBO",
    "oracle": "Oracle",
}
"""Our policy names -> the paper's (and authors_results') names."""

AUTHORS_SET = {"paper3": "3 sources", "paper5": "5 sources", "paper7": "7 sources"}

EPILOG = """\
examples:
  dias-bench --algorithms dias,greedybo --sets paper3,paper5 --trials 30 --out runs/b1
      the first 30 trials of two paper sets, for two algorithms
  dias-bench --scenario-dir my_maps --algorithms dias --out runs/b2
      every my_maps/*.json scenario, as one set named my_maps
  dias-bench --quick --out runs/ci
      3 trials per set, at most 300 iterations: a smoke test

Rerunning a command with the same --out runs only the trials not yet in
OUT/trials.jsonl; OUT/table.md and OUT/fig2.png are made from all of them.

{settings}

exit status: 0 when the benchmark completed (failing to find every source is a
result); 1 when some trials failed to run; 2 for bad input; 130 when
interrupted (finished trials are kept).
""".replace("{settings}", SETTING_NAMES)


def build_parser() -> argparse.ArgumentParser:
    """The command line; kept separate so that tests and docs can inspect it."""
    from agent.policies import POLICIES

    p = OneLineParser(
        prog=PROG,
        description=textwrap.fill(
            "Run algorithms x scenario sets x trials in worker processes, append each "
            "finished trial to OUT/trials.jsonl, and write the paper's Table I (OUT/table.md, "
            "with the authors' figures beside ours) and Fig. 2 (OUT/fig2.png).",
            78,
        ),
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    what = p.add_argument_group("what to run")
    what.add_argument(
        "--algorithms",
        metavar="A,B,...",
        help=f"comma list of policies: {', '.join(POLICIES)} (default: all)",
    )
    what.add_argument(
        "--sets",
        metavar="S,T,...",
        help=f"comma list of paper sets: {', '.join(PAPER_SETS)} "
        "(default: all, or none with --scenario-dir)",
    )
    what.add_argument(
        "--scenario-dir",
        type=Path,
        metavar="DIR",
        help="also run every DIR/*.json scenario (sorted), as one set named after DIR",
    )
    what.add_argument(
        "--trials",
        metavar="N|A-B",
        help=f"the first N trials of each set (default {DEFAULT_TRIALS}; capped at the set's "
        "size), or the trials A to B inclusive",
    )
    what.add_argument(
        "--seed", type=int, default=0, metavar="S", help="measurement noise seed (default 0)"
    )
    what.add_argument(
        "--max-iters",
        type=int,
        metavar="N",
        help=f"iteration cap per trial (default {DEFAULT_MAX_ITERS}, the authors'); "
        "a trial that hits it counts as N iterations and a failure",
    )
    what.add_argument(
        "-p",
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="change one algorithm setting for every run, e.g. -p beta=3 (repeatable)",
    )
    what.add_argument(
        "--quick",
        action="store_true",
        help=f"{QUICK_TRIALS} trials per set and --max-iters {QUICK_MAX_ITERS}, "
        "unless given explicitly",
    )
    how = p.add_argument_group("how")
    how.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        metavar="N",
        help="worker processes (default: all cores, here %(default)s); 1 runs in this process",
    )
    how.add_argument(
        "--out",
        type=Path,
        default=Path("runs/bench"),
        metavar="DIR",
        help="where trials.jsonl, table.md and fig2.png go (default runs/bench)",
    )
    how.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    how.add_argument("--no-figure", action="store_true", help="do not draw fig2.png")
    return p


@dataclass(frozen=True)
class Task:
    """One trial to run: everything a worker needs, and the key it is recorded under."""

    algorithm: str
    set: str
    trial: int
    scenario: Scenario
    seed: int
    max_iters: int
    params: tuple[str, ...]
    key: str
    expected: float


# ---------------------------------------------------------------- inputs


def _comma_list(text: str, allowed: Iterable[str], what: str) -> list[str]:
    allowed = list(allowed)
    names = [x.strip() for x in text.split(",") if x.strip()]
    if not names:
        raise UsageError(f"--{what} is empty")
    unknown = [x for x in names if x not in allowed]
    if unknown:
        raise UsageError(
            f"--{what}: unknown {', '.join(map(repr, unknown))} (choose from {', '.join(allowed)})"
        )
    return list(dict.fromkeys(names))


def parse_trials(text: str) -> tuple[int, int | None]:
    """``N`` -> (0, N) (the first N), ``A-B`` -> (A, B + 1); (start, stop or None)."""
    m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", text)
    if not m:
        raise UsageError(f"--trials must be N or A-B, got {text!r}")
    if m.group(2) is None:
        n = int(m.group(1))
        if n < 1:
            raise UsageError(f"--trials must be >= 1, got {n}")
        return 0, n
    lo, hi = int(m.group(1)), int(m.group(2))
    if hi < lo:
        raise UsageError(f"--trials {text}: the range is empty")
    return lo, hi + 1


def settings_overrides(params: list[str]) -> dict[str, Any]:
    """The -p settings as their differences from the defaults, so that ``beta=2`` and no -p,
    or ``beta=3`` and ``beta=3.0``, make the same key."""
    try:
        settings = Settings().with_overrides(params)
    except (ValueError, TypeError) as e:
        raise UsageError(f"--param: {e}") from None
    base, new = _flat(Settings().to_dict()), _flat(settings.to_dict())
    return json.loads(json.dumps({k: v for k, v in new.items() if base.get(k) != v}))


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = list(v) if isinstance(v, tuple) else v
    return out


def fingerprint(scenario: Scenario) -> str:
    """A short hash of the scenario, so an edited scenario file is not taken as done."""
    text = json.dumps(scenario.to_dict(), sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def make_key(
    algorithm: str,
    set_name: str,
    trial: int,
    scenario: Scenario,
    seed: int,
    max_iters: int,
    overrides: dict[str, Any],
) -> str:
    """The canonical JSON of a trial's inputs: equal strings, equal runs."""
    return canonical(
        {
            "algorithm": algorithm,
            "set": set_name,
            "trial": trial,
            "scenario": scenario.name,
            "scenario_sha": fingerprint(scenario),
            "seed": seed,
            "max_iters": max_iters,
            "settings": overrides,
        }
    )


def canonical(key: Any) -> str:
    """One string per key object (sorted, compact), to compare a line's key with a task's."""
    if not isinstance(key, dict):
        raise TypeError("a key is a JSON object")
    return json.dumps(key, sort_keys=True, separators=(",", ":"), allow_nan=False)


def load_sets(args: argparse.Namespace) -> dict[str, list[tuple[int, Scenario]]]:
    """The chosen sets as (trial, scenario) lists, cut to --trials (raises UsageError)."""
    start, stop = parse_trials(args.trials) if args.trials else (0, None)
    if stop is None:
        stop = QUICK_TRIALS if args.quick else DEFAULT_TRIALS
    if args.sets is not None:
        names = _comma_list(args.sets, PAPER_SETS, "sets")
    else:
        names = [] if args.scenario_dir is not None else list(PAPER_SETS)
    pools: dict[str, list[Any]] = {name: list(range(n_trials(name))) for name in names}
    files: list[Path] = []
    if args.scenario_dir is not None:
        d = args.scenario_dir
        if not d.is_dir():
            raise UsageError(f"--scenario-dir {d} is not a directory")
        files = sorted(d.glob("*.json"))
        if not files:
            raise UsageError(f"--scenario-dir {d} has no *.json scenario files")
        dir_name = d.resolve().name or "scenarios"
        if dir_name in pools:
            raise UsageError(f"--scenario-dir {d}: its name {dir_name!r} is already a set")
        pools[dir_name] = files
    sets: dict[str, list[tuple[int, Scenario]]] = {}
    notes = []
    for name, pool in pools.items():
        chosen = list(range(len(pool)))[start:stop]
        if args.trials and (stop > len(pool) or not chosen):
            notes.append(
                f"{PROG}: note: {name} has {len(pool)} trials (0-{len(pool) - 1}); "
                f"running {len(chosen)} of them"
            )
        if not chosen:
            continue
        if name in PAPER_SETS:
            sets[name] = [(t, paper_trial(name, t)) for t in chosen]
        else:
            sets[name] = [(t, Scenario.load(pool[t])) for t in chosen]
    if not sets:
        raise UsageError(f"--trials {args.trials}: no set has trials in that range")
    for note in notes:
        print(note, file=sys.stderr)
    return sets


def expected_cost(algorithm: str, set_name: str, scenario: Scenario) -> float:
    """A rough cost (robot-iterations) to start the longest trials first, so that the last
    worker does not finish long after the others."""
    known = authors_results()["results"].get(AUTHORS_SET.get(set_name, ""), {})
    iters = known.get(DISPLAY.get(algorithm, ""), {}).get("iterations_mean")
    return float(iters or 20 * scenario.n_sources) * scenario.n_robots


def make_tasks(args: argparse.Namespace) -> tuple[list[Task], int, tuple[str, ...]]:
    """Every (algorithm, set, trial) the command asks for, in table order."""
    from agent.policies import POLICIES

    if args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1, got {args.jobs}")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    max_iters = args.max_iters
    if max_iters is None:
        max_iters = QUICK_MAX_ITERS if args.quick else DEFAULT_MAX_ITERS
    if max_iters < 1:
        raise UsageError(f"--max-iters must be >= 1, got {max_iters}")
    if args.algorithms is not None:
        algorithms = _comma_list(args.algorithms, POLICIES, "algorithms")
    else:
        algorithms = list(POLICIES)
    overrides = settings_overrides(args.param)
    params = tuple(args.param)
    sets = load_sets(args)
    tasks = [
        Task(
            algorithm=a,
            set=s,
            trial=t,
            scenario=sc,
            seed=args.seed,
            max_iters=max_iters,
            params=params,
            key=make_key(a, s, t, sc, args.seed, max_iters, overrides),
            expected=expected_cost(a, s, sc),
        )
        for a in algorithms
        for s, trials in sets.items()
        for t, sc in trials
    ]
    return tasks, max_iters, tuple(algorithms)


# ---------------------------------------------------------------- the record file


def read_records(path: Path) -> tuple[dict[str, dict], int]:
    """The finished trials by key (first line wins) and the number of unreadable lines,
    e.g. the half-written last line of a crashed run."""
    records: dict[str, dict] = {}
    bad = 0
    if not path.exists():
        return records, bad
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            key = canonical(rec["key"])
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            bad += 1
            continue
        records.setdefault(key, rec)
    return records, bad


def open_records(path: Path):
    """The record file for appending; a half-written last line is closed off first, so that
    the next record starts on a line of its own (the broken line stays unreadable, ignored)."""
    if path.exists() and path.stat().st_size > 0:
        with path.open("rb") as f:
            f.seek(-1, os.SEEK_END)
            ends_clean = f.read(1) == b"\n"
        if not ends_clean:
            with path.open("ab") as f:
                f.write(b"\n")
    return path.open("a", encoding="utf-8")


# ---------------------------------------------------------------- running


def run_one(task: Task) -> dict[str, Any]:
    """Run one trial (in a worker) and return its record line."""
    from dias.sim import simulate

    result = simulate(
        task.scenario,
        policy=task.algorithm,
        settings=Settings().with_overrides(list(task.params)),
        seed=task.seed,
        max_iters=task.max_iters,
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
            "settings": json.loads(task.key)["settings"],
            "iterations": result["iterations"],
            "all_found": result["all_found"],
            "found": found,
            "n_sources": len(result["sources"]),
            "iterations_run": result["iterations_run"],
            "found_rule": result["found_rule"],
            "decision_ms_median": result["decision_ms_median"],
            "wall_s": result["timing"]["wall_s"],
            "wrmse": result["wrmse"],
        }
    )


def _worker_init() -> None:
    """Workers leave Ctrl-C to the parent, which stops them: no traceback per worker."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class Interrupted(Exception):
    """Ctrl-C during the runs; the pool has been stopped."""


def run_tasks(
    todo: list[Task], jobs: int, sink, quiet: bool
) -> tuple[int, list[tuple[Task, BaseException]]]:
    """Run ``todo`` (largest first), writing each record to ``sink`` as it finishes; return
    the number done and the failures."""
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
    if jobs > 1 and len(todo) > 1:
        pool = ProcessPoolExecutor(
            min(jobs, len(todo)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init,
        )
    bar = tqdm(
        total=len(todo), desc=PROG, unit="trial", file=sys.stderr, disable=quiet, smoothing=0.1
    )
    try:
        if pool is None:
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


# ---------------------------------------------------------------- the table


@dataclass
class Cell:
    """One algorithm on one set: the trials' iteration counts (failures at the cap)."""

    iterations: list[int]
    successes: int

    @property
    def n(self) -> int:
        return len(self.iterations)

    @property
    def mean(self) -> float:
        return statistics.fmean(self.iterations)

    @property
    def sd(self) -> float | None:
        return statistics.stdev(self.iterations) if self.n > 1 else None


def cells(records: list[dict]) -> dict[tuple[str, str], Cell]:
    """The records grouped by (algorithm, set)."""
    out: dict[tuple[str, str], Cell] = {}
    for r in records:
        c = out.setdefault((r["algorithm"], r["set"]), Cell([], 0))
        c.iterations.append(int(r["iterations"]))
        c.successes += bool(r["all_found"])
    return out


def _mean_sd(mean: float, sd: float | None) -> str:
    return f"{mean:.1f}" if sd is None else f"{mean:.1f} ± {sd:.1f}"


def _row(values: Iterable[str]) -> str:
    return "| " + " | ".join(values) + " |"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    return [_row(header), _row(["---"] * len(header)), *(_row(r) for r in rows)]


def table_md(
    records: list[dict],
    algorithms: tuple[str, ...],
    sets: list[str],
    max_iters: int,
    command: str,
    *,
    figure: bool,
) -> tuple[str, str]:
    """table.md and the short stdout summary (Table I alone)."""
    by = cells(records)
    found_rule = sorted({str(r["found_rule"]) for r in records}) or ["?"]
    main = _table(
        ["algorithm", *sets],
        [
            [
                a,
                *(
                    "—"
                    if (c := by.get((a, s))) is None
                    else f"{_mean_sd(c.mean, c.sd)} (success {c.successes}/{c.n})"
                    for s in sets
                ),
            ]
            for a in algorithms
        ],
    )
    lines = [
        "# Benchmark: iterations to find every source (Table I)",
        "",
        f"Command: `{command}`",
        "",
        *main,
        "",
        f"Mean ± sd over trials of the iterations until every source was found "
        f"(found rule: {', '.join(found_rule)}). A trial that did not find every source "
        f"within its cap ({max_iters} iterations) counts as {max_iters} iterations, which "
        f"raises the mean, and lowers the success rate k/n.",
    ]
    if any(a == "oracle" for a, _ in by):
        rows = []
        for a in algorithms:
            row = [a]
            for s in sets:
                c, o = by.get((a, s)), by.get(("oracle", s))
                row.append(
                    "—" if c is None or o is None or o.mean == 0 else f"{c.mean / o.mean:.2f}"
                )
            rows.append(row)
        lines += [
            "",
            "## Ratio to the oracle",
            "",
            *_table(["algorithm", *sets], rows),
            "",
            "Each algorithm's mean divided by the oracle's mean on the same set.",
        ]
    paper = [s for s in sets if s in AUTHORS_SET]
    if paper:
        theirs = authors_results()["results"]
        rows = []
        for s in paper:
            for a in algorithms:
                c = by.get((a, s))
                ref = theirs.get(AUTHORS_SET[s], {}).get(DISPLAY.get(a, a))
                ours = "—" if c is None else f"{_mean_sd(c.mean, c.sd)} ({c.successes}/{c.n})"
                them = (
                    "—"
                    if ref is None
                    else f"{_mean_sd(ref['iterations_mean'], ref['iterations_sd'])} "
                    f"({ref['trials']} trials)"
                )
                ratio = (
                    "—"
                    if c is None or ref is None or not ref["iterations_mean"]
                    else f"{c.mean / ref['iterations_mean']:.2f}"
                )
                rows.append([s, f"{a} ({DISPLAY.get(a, a)})", ours, them, ratio])
        lines += [
            "",
            "## Ours beside the authors' recorded figures",
            "",
            *_table(["set", "algorithm", "ours (success)", "authors", "ours / authors"], rows),
            "",
            "Authors: the per-trial logs the DIAS authors published (fieldsim/data/"
            "authors_results.json), which match the paper's Table I; — where they have none.",
        ]
    if figure:
        lines += [
            "",
            "## Fig. 2",
            "",
            "![Fig. 2](fig2.png)",
            "",
            "Mean WRMSE of the swarm's estimate against iteration (band: ± one sd over "
            "trials), one panel per set. A trial stops when every source is found; it then "
            "contributes its last WRMSE to every later iteration (the authors' logs stop at "
            "completion, so their curves average the trials still running). Circles: the "
            "authors' recorded means where they have them.",
        ]
    summary = "\n".join(main)
    return "\n".join(lines) + "\n", summary


# ---------------------------------------------------------------- main


def bench(args: argparse.Namespace, command: str) -> int | str:
    """Run what is missing, then write table.md and fig2.png from every matching record."""
    tasks, max_iters, algorithms = make_tasks(args)
    out = make_out_dir(args.out)
    path = out / TRIALS_FILE
    have, bad = read_records(path)
    if bad:
        print(f"{PROG}: note: ignored {bad} unreadable line(s) in {path}", file=sys.stderr)
    todo = [t for t in tasks if t.key not in have]
    if len(todo) < len(tasks):
        print(
            f"{PROG}: note: {len(tasks) - len(todo)} of {len(tasks)} trials already in {path}; "
            f"running {len(todo)}",
            file=sys.stderr,
        )
    failures: list[tuple[Task, BaseException]] = []
    if todo:
        with open_records(path) as sink:
            try:
                _, failures = run_tasks(todo, args.jobs, sink, args.quiet)
            except Interrupted:
                print(
                    f"{PROG}: interrupted; finished trials are kept in {path} "
                    "(rerun the same command to resume)",
                    file=sys.stderr,
                )
                return 130
        have, _ = read_records(path)
    records = [have[t.key] for t in tasks if t.key in have]
    sets = list(dict.fromkeys(t.set for t in tasks))
    figure = not args.no_figure and bool(records)
    text, summary = table_md(records, algorithms, sets, max_iters, command, figure=figure)
    (out / "table.md").write_text(text, encoding="utf-8")
    written = [out / "table.md"]
    if figure:
        from dias.benchfig import fig2

        fig2(records, algorithms, sets, max_iters, out / "fig2.png")
        written.append(out / "fig2.png")
    print(summary)
    print(f"{len(records)} trials; wrote {', '.join(map(str, written))}")
    if failures:
        task, err = failures[0]
        print(
            f"{PROG}: error: {len(failures)} trial(s) failed to run (first: {task.algorithm} on "
            f"{task.scenario.name}: {' '.join(str(err).split()) or type(err).__name__}); "
            "rerun to retry them",
            file=sys.stderr,
        )
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``dias-bench``; returns the exit status instead of exiting."""
    words = sys.argv[1:] if argv is None else list(argv)
    command = shlex.join([PROG, *words])
    return run_tool(
        PROG,
        build_parser(),
        words,
        lambda args: bench(args, command),
        bad_input=(ScenarioError,),
    )


if __name__ == "__main__":
    raise SystemExit(main())
