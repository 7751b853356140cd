"""``dias-study confirm``: what it costs to confirm sources without ground truth.

A simulated robot asks the field server whether a source is where it stands (``detect``);
a real one cannot.  With ``-p confirm=measured`` a robot declares a source only where its
measurements show a peak (agent.measured_sources).  This study runs the same trials both
ways and reports, for each set, how often every source was found, the iterations it took,
the declarations that were false (farther than the found radius from every true source)
and the sources missed at the cap.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from statistics import mean, median

from dias.bench.tasks import Task
from dias.study.trials import bench_tasks

RULES = ("field", "measured")


@dataclass(frozen=True)
class Row:
    """One confirmation rule on one set."""

    rule: str
    set: str
    trials: int
    all_found: int
    iterations_mean: float  # over every trial, a trial that did not finish at the cap
    iterations_median: float
    declarations: int  # distinct ids declared (measured: scored by place)
    false: int  # of which near no true source
    missed: int  # sources not found by the cap, over all trials

    @property
    def false_share(self) -> float:
        return self.false / self.declarations if self.declarations else 0.0


def study_tasks(args: argparse.Namespace) -> dict[str, list[Task]]:
    """The benchmark trials of each rule, as ``dias-bench`` would make them."""
    return {rule: bench_tasks(args, [f"confirm={rule}"]) for rule in RULES}


def summarise(by_rule: dict[str, list[Task]], records: dict[str, dict]) -> list[Row]:
    rows = []
    for rule, tasks in by_rule.items():
        recs = [(t, records[t.key]) for t in tasks if t.key in records]
        for name in dict.fromkeys(t.set for t, _ in recs):
            mine = [r for t, r in recs if t.set == name]
            iters = [r["iterations"] for r in mine]
            declared = [r.get("declarations") or {"total": 0, "false": 0} for r in mine]
            rows.append(
                Row(
                    rule=rule,
                    set=name,
                    trials=len(mine),
                    all_found=sum(r["all_found"] for r in mine),
                    iterations_mean=mean(iters),
                    iterations_median=median(iters),
                    declarations=sum(d["total"] for d in declared),
                    false=sum(d["false"] for d in declared),
                    missed=sum(r["n_sources"] - r["found"] for r in mine),
                )
            )
    return rows


def table_md(rows: list[Row], command: str, max_iters: int) -> str:
    field = {r.set: r for r in rows if r.rule == "field"}
    lines = [
        "# Sources confirmed by the field, or from measurements alone",
        "",
        f"Command: `{command}`",
        "",
        "| set | confirmed by | trials | every source found | iterations, mean (median) | "
        "against the field | declarations | false | sources missed |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ref = field.get(r.set)
        ratio = f"{r.iterations_mean / ref.iterations_mean:.2f}x" if ref else "-"
        declared = f"{r.declarations}" if r.rule == "measured" else "-"
        false = f"{r.false} ({100 * r.false_share:.1f}%)" if r.rule == "measured" else "-"
        lines.append(
            f"| {r.set} | {r.rule} | {r.trials} | {r.all_found} | {r.iterations_mean:.1f} "
            f"({r.iterations_median:g}) | {ratio} | {declared} | {false} | {r.missed} |"
        )
    lines += [
        "",
        f"A trial that did not find every source counts {max_iters} iterations (the cap). "
        "A false declaration is one farther than the found radius from every true source; "
        "the field's rule declares only where the field says a source is, so it has none.",
        "",
    ]
    return "\n".join(lines)


def figure(rows: list[Row], path: Path) -> None:
    """Mean iterations per set, one bar per rule, with the false declarations marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dias.figures import fitted_suptitle, save

    sets = list(dict.fromkeys(r.set for r in rows))
    fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    width = 0.38
    for k, rule in enumerate(RULES):
        mine = {r.set: r for r in rows if r.rule == rule}
        xs = [i + (k - 0.5) * width for i in range(len(sets))]
        heights = [mine[s].iterations_mean if s in mine else 0 for s in sets]
        bars = ax.bar(xs, heights, width, label=f"confirmed by {rule}")
        if rule == "measured":
            for bar, s in zip(bars, sets, strict=True):
                if s in mine:
                    r = mine[s]
                    ax.annotate(f"{r.false} false of {r.declarations}\n{r.all_found}/{r.trials} "
                                "all found", (bar.get_x() + width / 2, bar.get_height()),
                                textcoords="offset points", xytext=(0, 3), ha="center",
                                fontsize="small")  # fmt: skip
    ax.set_xticks(range(len(sets)), sets)
    ax.set_ylabel("iterations to find every source (mean)")
    ax.legend(loc="upper left")
    fitted_suptitle(fig, "what confirming sources without ground truth costs")
    save(fig, path, dpi=120)
    plt.close(fig)
