"""``dias-study stop``: how sure the swarm must be before it stops by itself.

With ``-p stop=self`` the robots stop when, beyond the declared sources, every
point of their cells has been seen and the residual's upper bound
``residual + stop_beta * sigma`` is below ``stop_level`` there.  A larger
``stop_beta`` (the confidence) misses fewer sources and runs longer past the
last find.  This study runs the same trials for several ``stop_beta`` values and
reports, for each, how often the swarm stopped with a source still missing and
its mean overrun: the trade-off curve.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from statistics import mean

from dias.bench.tasks import Task
from dias.study.trials import bench_tasks
from swarm.cliutil import UsageError


@dataclass(frozen=True)
class Row:
    """One ``stop_beta`` on one group of sets."""

    beta: float
    group: str
    trials: int
    missed: int  # stopped by itself with a source still missing
    capped: int  # reached the iteration cap without stopping
    stop_at: float  # mean stop iteration of the trials that stopped
    overrun: float  # mean iterations past the last find, of those that stopped, all found

    @property
    def miss_rate(self) -> float:
        return self.missed / self.trials if self.trials else 0.0


def parse_betas(text: str) -> list[float]:
    """``0,1,2`` -> [0.0, 1.0, 2.0]: finite, non-negative, at least one."""
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--betas must be a comma list of numbers, got {text!r}") from None
    if not values or any(not (v >= 0.0 and v < float("inf")) for v in values):
        raise UsageError(f"--betas must be finite numbers >= 0, got {text!r}")
    return list(dict.fromkeys(values))


def study_tasks(args: argparse.Namespace) -> dict[float, list[Task]]:
    """The benchmark trials of every ``stop_beta``, as ``dias-bench`` would make them."""
    return {
        beta: bench_tasks(args, ["stop=self", f"stop_beta={beta:g}"])
        for beta in parse_betas(args.betas)
    }


def _group(set_name: str) -> str:
    """paper3/5/7 -> paper, hard4/6/8 -> hard; other sets stand alone."""
    for family in ("paper", "hard"):
        if set_name.startswith(family):
            return family
    return set_name


def summarise(
    by_beta: dict[float, list[Task]], records: dict[str, dict], max_iters: int
) -> list[Row]:
    """A row per (stop_beta, group of sets) and one for all of them, from the records."""
    rows = []
    for beta, tasks in by_beta.items():
        recs = [(t, records[t.key]) for t in tasks if t.key in records]
        groups = list(dict.fromkeys(_group(t.set) for t, _ in recs))
        for group in [*groups, "all"] if len(groups) > 1 else groups:
            mine = [r for t, r in recs if group == "all" or _group(t.set) == group]
            stopped = [r for r in mine if r["stop"]["at"] < max_iters]
            clean = [r for r in stopped if r["stop"]["missed"] == 0]
            rows.append(
                Row(
                    beta=beta,
                    group=group,
                    trials=len(mine),
                    missed=sum(r["stop"]["missed"] > 0 for r in stopped),
                    capped=len(mine) - len(stopped),
                    stop_at=mean(r["stop"]["at"] for r in stopped) if stopped else float("nan"),
                    overrun=mean(r["stop"]["overrun"] for r in clean) if clean else float("nan"),
                )
            )
    return rows


def table_md(rows: list[Row], command: str, max_iters: int) -> str:
    lines = [
        "# Stopping by itself: confidence against overrun",
        "",
        f"Command: `{command}`",
        "",
        "| stop_beta | sets | trials | stopped with a source missed | reached the cap "
        f"({max_iters}) | mean stop iteration | mean overrun |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.beta:g} | {r.group} | {r.trials} | {r.missed} ({100 * r.miss_rate:.1f}%) | "
            f"{r.capped} | {r.stop_at:.1f} | {r.overrun:.1f} |"
        )
    lines += [
        "",
        "A trial stopped with a source missed when the robots agreed that nothing was left "
        "while the field still held an undeclared source. The overrun is the iterations "
        "from the last find to the stop, over the trials that stopped with everything "
        "found; the stop iteration is over every trial that stopped by itself.",
        "",
    ]
    return "\n".join(lines)


def figure(rows: list[Row], path: Path) -> None:
    """Left: sources missed at stop against mean overrun, a point per stop_beta (the
    trade-off curve); right: the overrun and the stop iteration against stop_beta."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dias.figures import fitted_suptitle, save

    fig, (curve, cost) = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    for group in dict.fromkeys(r.group for r in rows):
        mine = sorted((r for r in rows if r.group == group), key=lambda r: r.beta)
        betas = [r.beta for r in mine]
        overrun, missed = [r.overrun for r in mine], [100 * r.miss_rate for r in mine]
        (line,) = curve.plot(
            overrun, missed, marker="o", label=f"{group} ({mine[0].trials} trials)"
        )
        if group == rows[-1].group:  # label the points once, on the last group's line
            for r, x, y in zip(mine, overrun, missed, strict=True):
                curve.annotate(f"β={r.beta:g}", (x, y), textcoords="offset points", xytext=(0, 8),
                               ha="center")  # fmt: skip
        cost.plot(betas, overrun, marker="o", color=line.get_color(), label=f"{group}: overrun")
        cost.plot(betas, [r.stop_at for r in mine], marker="s", ls="--", color=line.get_color(),
                  label=f"{group}: stop iteration")  # fmt: skip
    curve.axhline(3.0, color="grey", lw=0.8, ls="--", label="3% of trials")
    curve.set_ylim(-0.5, max(5.0, max(100 * r.miss_rate for r in rows) + 1.0))
    curve.set_xlabel("mean overrun past the last find [iterations]")
    curve.set_ylabel("trials stopped with a source missed [%]")
    curve.set_title("sources missed against overrun, one point per stop_beta")
    curve.legend(loc="upper right")
    cost.set_xlabel("stop_beta (the confidence: UCB = residual + stop_beta sigma)")
    cost.set_ylabel("iterations (mean)")
    cost.set_title("what the confidence costs")
    cost.legend(fontsize="small")
    fitted_suptitle(fig, "--stop self: the swarm decides it is done")
    save(fig, path, dpi=120)
    plt.close(fig)
