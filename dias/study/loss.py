"""``dias-study loss``: how consensus and the search hold up when messages are lost.

The grid sweeps the independent loss rate of the gossip (consensus) messages and the
number of gossip rounds t_c, on the paper's three-robot trials and on our six- and
ten-robot swarms (``swarm6``, ``swarm10``), whose neighbour graphs are not complete.  At
the middle t_c it also runs the other loss models: the same rate on every kind of
message (state, samples and sources too), bursty Gilbert-Elliott loss, and an outage of
the link between robots 0 and 1.  Each point reports the consensus disagreement left
after t_c rounds (dias.disagreement), the iterations to find every source against the
lossless run, the share of trials that found every source, and the WRMSE at fixed
iterations.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from pathlib import Path
from statistics import mean, median

from dias.bench.tasks import Task
from dias.study.trials import bench_tasks
from swarm.cliutil import UsageError

ALL_KINDS = "consensus,state,samples,sources"
MODEL_HELP = {
    "kinds": "--loss P on every kind (consensus, state, samples, sources)",
    "burst": "Gilbert-Elliott bursts on the gossip: enter 0.05, leave 0.2 (20% bad)",
    "outage": "every message between robots 0 and 1 lost for iterations 10-40",
}


@dataclass(frozen=True)
class Point:
    """One loss setting of the grid."""

    model: str  # independent, kinds, burst or outage
    p: float
    rounds: int

    def options(self, loss_seed: int) -> list[str]:
        argv = ["--loss", repr(self.p), "--loss-seed", str(loss_seed)]
        if self.model == "kinds":
            argv += ["--loss-kinds", ALL_KINDS]
        elif self.model == "burst":
            argv += ["--loss-burst", "0.05,0.2"]
        elif self.model == "outage":
            argv += ["--loss-kinds", ALL_KINDS, "--loss-outage", "0,1,10,40"]
        return [*argv, "-p", f"consensus_rounds={self.rounds}"]

    @property
    def label(self) -> str:
        return {"independent": f"independent {self.p:g}", "kinds": f"every kind {self.p:g}",
                "burst": "bursty", "outage": "outage 0-1"}[self.model]  # fmt: skip


def _numbers(text: str, kind: type, what: str, lo: float, hi: float) -> list:
    try:
        values = [kind(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--{what} must be a comma list of numbers, got {text!r}") from None
    if not values or any(not lo <= v <= hi for v in values):
        raise UsageError(f"--{what} must be numbers in [{lo:g}, {hi:g}], got {text!r}")
    return sorted(set(values))


def grid(args: argparse.Namespace) -> list[Point]:
    """The independent sweep (every loss x every t_c), then the other models at the middle
    t_c and the middle nonzero loss."""
    losses = _numbers(args.losses, float, "losses", 0.0, 1.0)
    rounds = _numbers(args.rounds, int, "rounds", 1, 256)
    models = [m.strip() for m in args.models.split(",") if m.strip() and m.strip() != "none"]
    unknown = sorted(set(models) - set(MODEL_HELP))
    if unknown:
        raise UsageError(f"--models: unknown {unknown} (choose from {', '.join(MODEL_HELP)})")
    points = [Point("independent", p, r) for r in rounds for p in losses]
    mid_r = rounds[len(rounds) // 2]
    lossy = [p for p in losses if p > 0] or [0.2]
    mid_p = lossy[(len(lossy) - 1) // 2]
    for m in dict.fromkeys(models):
        points.append(Point(m, mid_p if m == "kinds" else 0.0, mid_r))
    if Point("independent", 0.0, mid_r) not in points:
        points.append(Point("independent", 0.0, mid_r))
    return points


def study_tasks(args: argparse.Namespace) -> dict[Point, list[Task]]:
    """The benchmark trials of every point, as ``dias-bench`` would make them."""
    return {point: bench_tasks(args, options=point.options(args.loss_seed)) for point in grid(args)}


@dataclass(frozen=True)
class Row:
    """One point on one set."""

    set: str
    point: Point
    trials: int
    found_all: int
    iterations: float  # mean, a trial that hit the cap counted at the cap
    vs_lossless: float  # iterations over the lossless run's at the same t_c
    c_k: float  # mean remaining share of the c_k disagreement
    i_k: float  # the same for I_k
    distance: float  # mean c_k distance from the true average after t_c rounds
    density: float  # mean neighbour-graph density (degree / (n - 1))
    wrmse: tuple[float, ...]  # median WRMSE at the --wrmse-at iterations

    @property
    def success(self) -> float:
        return self.found_all / self.trials if self.trials else 0.0


def wrmse_at(record: dict, t: int) -> float:
    """The WRMSE after iteration t; a run that ended earlier (every source found) is taken
    at its last iteration, its estimate no longer changing."""
    curve = record["wrmse"]
    return float(curve[min(t, len(curve)) - 1]) if curve else float("nan")


def summarise(
    by_point: dict[Point, list[Task]], records: dict[str, dict], at: list[int]
) -> list[Row]:
    """A row per (set, point), in grid order within each set."""
    rows: list[Row] = []
    sets = list(dict.fromkeys(t.set for ts in by_point.values() for t in ts))
    base: dict[tuple[str, int], float] = {}
    for s in sets:
        for point, tasks in by_point.items():
            recs = [records[t.key] for t in tasks if t.set == s and t.key in records]
            if not recs:
                continue
            cons = [r["consensus"] for r in recs if r.get("consensus")]
            its = mean(r["iterations"] for r in recs)
            if point.model == "independent" and point.p == 0.0:
                base[(s, point.rounds)] = its
            rows.append(
                Row(
                    set=s,
                    point=point,
                    trials=len(recs),
                    found_all=sum(bool(r["all_found"]) for r in recs),
                    iterations=its,
                    vs_lossless=float("nan"),
                    c_k=mean(c["c_k"]["remaining"] for c in cons) if cons else float("nan"),
                    i_k=mean(c["I_k"]["remaining"] for c in cons) if cons else float("nan"),
                    distance=mean(c["c_k"]["after"] for c in cons) if cons else float("nan"),
                    density=mean(c["density"] for c in cons) if cons else float("nan"),
                    wrmse=tuple(median(wrmse_at(r, t) for r in recs) for t in at),
                )
            )
    # the ratio last: a row's lossless baseline may come after it in grid order
    return [
        replace(r, vs_lossless=r.iterations / b if (b := base.get((r.set, r.point.rounds)))
                else float("nan"))
        for r in rows
    ]  # fmt: skip


def table_md(rows: list[Row], command: str, at: list[int], max_iters: int) -> str:
    wr = " | ".join(f"WRMSE @{t}" for t in at)
    lines = [
        "# Consensus under message loss",
        "",
        f"Command: `{command}`",
        "",
        "Remaining: the share of the robots' disagreement on c_k and I_k that the t_c gossip "
        "rounds left (0: every robot holds the true swarm average; 1: no averaging), over "
        "the iterations. Distance: the robots' RMS distance from the true average of c_k "
        "after the rounds. Density: neighbours per robot over n - 1 (1: a complete graph). "
        f"Iterations: mean to find every source, a trial that did not counted at {max_iters}; "
        "× lossless: over the lossless run at the same t_c. WRMSE: the median at that "
        "iteration (a run that ended earlier at its last).",
        "",
        f"| set | loss | t_c | trials | found all | iterations | × lossless | c_k remaining "
        f"| I_k remaining | distance | density | {wr} |",
        "|---|---|---|---|---|---|---|---|---|---|---|" + "---|" * len(at),
    ]
    for r in rows:
        w = " | ".join(f"{x:.4f}" for x in r.wrmse)
        lines.append(
            f"| {r.set} | {r.point.label} | {r.point.rounds} | {r.trials} | {r.found_all} "
            f"({100 * r.success:.0f}%) | {r.iterations:.1f} | {r.vs_lossless:.2f} | "
            f"{r.c_k:.3f} | {r.i_k:.3f} | {r.distance:.3f} | {r.density:.2f} | {w} |"
        )
    lines += [
        "",
        "Loss models: independent, each gossip message lost with probability p; every "
        "kind, the same p on state, samples and sources too; bursty, Gilbert-Elliott "
        "bursts on the gossip links (each link turns bad with probability 0.05 per "
        "iteration and good with 0.2, everything lost while bad); outage, every message "
        "between robots 0 and 1 lost for iterations 10-40. All are seeded, the same in "
        "both runtimes.",
        "",
    ]
    return "\n".join(lines)


def figure(rows: list[Row], path: Path) -> None:
    """Per set (columns): the iterations and the remaining c_k disagreement against the
    loss rate, a line per t_c; the other loss models as labelled markers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dias.figures import fitted_suptitle, save

    sets = list(dict.fromkeys(r.set for r in rows))
    fig, axes = plt.subplots(
        2, len(sets), figsize=(4.4 * len(sets), 7.5), squeeze=False, constrained_layout=True
    )
    markers = {"kinds": "s", "burst": "^", "outage": "D"}
    for col, s in enumerate(sets):
        its, dis = axes[0][col], axes[1][col]
        mine = [r for r in rows if r.set == s]
        for rounds in sorted({r.point.rounds for r in mine}):
            line = sorted(
                (r for r in mine if r.point.model == "independent" and r.point.rounds == rounds),
                key=lambda r: r.point.p,
            )
            ps = [r.point.p for r in line]
            (h,) = its.plot(ps, [r.iterations for r in line], marker="o", label=f"t_c={rounds}")
            dis.plot(ps, [r.c_k for r in line], marker="o", color=h.get_color(),
                     label=f"t_c={rounds}: c_k")  # fmt: skip
            dis.plot(ps, [r.i_k for r in line], ls="--", color=h.get_color(),
                     label=f"t_c={rounds}: I_k")  # fmt: skip
        for r in mine:
            if r.point.model in markers:  # at its loss rate; bursty at its share of bad
                x = {"kinds": r.point.p, "burst": 0.2, "outage": 0.0}[r.point.model]
                its.scatter([x], [r.iterations], marker=markers[r.point.model], color="black",
                            zorder=3, label=f"{r.point.label} (t_c={r.point.rounds})")  # fmt: skip
                dis.scatter([x], [r.c_k], marker=markers[r.point.model], color="black", zorder=3)
        trials = mine[0].trials
        its.set_title(
            f"{s} ({trials} trial{'s' if trials != 1 else ''}, graph density {mine[0].density:.2f})"
        )
        its.set_xlabel("gossip loss rate")
        its.set_ylabel("mean iterations to find every source")
        its.legend(fontsize="small")
        dis.set_xlabel("gossip loss rate")
        dis.set_ylabel("disagreement left after t_c rounds (share)")
        dis.set_ylim(-0.03, 1.05)
        dis.legend(fontsize="x-small", ncol=2)
    fitted_suptitle(
        fig, "DIAS under message loss: search cost (top) and consensus disagreement (bottom)"
    )
    save(fig, path, dpi=110)
    plt.close(fig)
