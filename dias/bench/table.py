"""The outputs made from the records: table.md (Table I, the ratio to the oracle, ours
beside the authors') and iterations.csv (every trial's iterations)."""

from __future__ import annotations

import csv
import io
import statistics
from collections.abc import Iterable
from dataclasses import dataclass

from dias.bench.authors import AUTHORS_SET, DISPLAY, authors_count, authors_entry
from fieldsim.paper import authors_results


@dataclass
class Cell:
    """One algorithm on one set: the trials' iteration counts (failures at the cap)."""

    iterations: list[int]
    successes: int
    counted: list[int]  # the same trials in the authors' count (dias.bench.authors)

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
        c = out.setdefault((r["algorithm"], r["set"]), Cell([], 0, []))
        c.iterations.append(int(r["iterations"]))
        c.successes += bool(r["all_found"])
        c.counted.append(authors_count(r))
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
    preset: str | None = None,
) -> tuple[str, str]:
    """table.md and the short stdout summary (Table I alone)."""
    by = cells(records)
    how = "the authors' preset" if preset == "authors" else "our defaults"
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
        f"Mean ± sd over trials of the iterations up to and including the last find "
        f"(found rule: {', '.join(found_rule)}; settings: {how}). A trial that did not "
        f"find every source within its cap ({max_iters} iterations) counts as {max_iters} "
        f"iterations, which raises the mean, and lowers the success rate k/n.",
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
        lines += _beside_authors(by, algorithms, paper, preset)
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


def label(algorithm: str, preset: str | None) -> str:
    """A row's name says how it was run: DIAS with the authors' settings is not DIAS."""
    name = f"{algorithm} ({DISPLAY.get(algorithm, algorithm)})"
    if algorithm.startswith("dias"):
        return f"{name}, " + ("authors' settings" if preset == "authors" else "our defaults")
    return name


def _beside_authors(
    by: dict[tuple[str, str], Cell], algorithms: tuple[str, ...], sets: list[str], preset
) -> list[str]:
    """Ours beside the authors' recorded figures, both in the authors' count."""
    theirs = authors_results()["results"]
    rows = []
    for s in sets:
        for a in algorithms:
            c = by.get((a, s))
            ref = authors_entry(theirs, s, a)
            if c is None:
                continue
            mean = statistics.fmean(c.counted)
            sd = statistics.stdev(c.counted) if c.n > 1 else None
            ours = f"{_mean_sd(mean, sd)} ({c.successes}/{c.n})"
            if ref is None:
                rows.append([s, label(a, preset), ours, "—", "—", "—"])
                continue
            them = f"{_mean_sd(ref['iterations_mean'], ref['iterations_sd'])} ({ref['trials']})"
            se = ((sd or 0) ** 2 / c.n + (ref["iterations_sd"] or 0) ** 2 / ref["trials"]) ** 0.5
            gap = "—" if se == 0 else f"{(mean - ref['iterations_mean']) / se:+.1f}"
            ratio = f"{mean / ref['iterations_mean']:.2f}"
            rows.append([s, label(a, preset), ours, them, ratio, gap])
    header = ["set", "algorithm", "ours (success)", "authors (trials)", "ours / authors"]
    return [
        "",
        "## Ours beside the authors' recorded figures",
        "",
        *_table([*header, "difference / s.e."], rows),
        "",
        "Both columns in the authors' count: the iteration of the last find plus one (their "
        "loop logs the iteration in which it notices that all are found; the table above "
        "counts up to the last find). Authors: the per-trial logs the DIAS authors published "
        "(fieldsim/data/authors_results.json), which match the paper's Table I. The last "
        "column is the difference of the means over its standard error.",
    ]


def iterations_csv(records: list[dict], algorithms: tuple[str, ...], sets: list[str]) -> str:
    """One row per trial, by set, then algorithm, then trial: the counts behind table.md's
    means, in a form a spreadsheet or a plot reads directly."""
    order = {(a, s): (i, j) for j, a in enumerate(algorithms) for i, s in enumerate(sets)}
    columns = ["algorithm", "set", "trial", "iterations", "all_found"]
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow([*columns, "wall_s"])
    for r in sorted(records, key=lambda r: order[r["algorithm"], r["set"]]):
        out.writerow([*(r[c] for c in columns), round(r["wall_s"], 2)])
    return buf.getvalue()
