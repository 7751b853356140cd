"""The outputs made from the records: table.md (Table I, the ratio to the oracle, ours
beside the authors') and iterations.csv (every trial's iterations)."""

from __future__ import annotations

import csv
import io
import statistics
from collections.abc import Iterable
from dataclasses import dataclass

from dias.bench.authors import AUTHORS_SET, DISPLAY, authors_entry
from fieldsim.paper import authors_results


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
                ref = authors_entry(theirs, s, a)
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
