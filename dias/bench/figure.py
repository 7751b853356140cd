"""Fig. 2 of the paper from benchmark records: mean WRMSE against iteration, per set."""

from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D

from dias.bench.authors import DISPLAY, authors_entry
from dias.figures import fitted_suptitle, save
from fieldsim.paper import authors_results

COLOURS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def x_limit(records: list[dict], max_iters: int) -> int:
    """Iterations shown: the 90th percentile of the panel's trials, at least 150 (the
    paper's axis), at most the cap."""
    its = [int(r["iterations"]) for r in records]
    p90 = float(np.percentile(its, 90)) if its else 0.0
    return max(1, min(max_iters, max(150, int(np.ceil(p90)))))


def padded(curves: list[list[float | None]], length: int) -> np.ndarray:
    """Trials x iterations; a trial that ended early holds its last value (NaN when none)."""
    out = np.full((len(curves), length), np.nan)
    for i, c in enumerate(curves):
        vals = np.array([np.nan if v is None else v for v in c[:length]], dtype=float)
        if vals.size:
            out[i, : vals.size] = vals
            out[i, vals.size :] = vals[-1]
    return out


def fig2(
    records: list[dict], algorithms: tuple[str, ...], sets: list[str], max_iters: int, path: Path
) -> None:
    """One panel per set, one line per algorithm (band: mean ± sd over trials)."""
    theirs = authors_results()["results"]
    fig, axes = plt.subplots(
        1, len(sets), figsize=(4.6 * len(sets) + 0.6, 4), squeeze=False, constrained_layout=True
    )
    for ax, s in zip(axes[0], sets, strict=True):
        here = [r for r in records if r["set"] == s]
        xmax = x_limit(here, max_iters)
        for k, a in enumerate(algorithms):
            curves = [r["wrmse"] for r in here if r["algorithm"] == a and r["wrmse"]]
            if not curves:
                continue
            colour = COLOURS[k % len(COLOURS)]
            data = padded(curves, xmax + 1)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                mean = np.nanmean(data, axis=0)
                sd = np.nanstd(data, axis=0)
            x = np.arange(xmax + 1)
            ax.plot(x, mean, color=colour, label=f"{DISPLAY.get(a, a)} (n={len(curves)})")
            ax.fill_between(x, mean - sd, mean + sd, color=colour, alpha=0.2, linewidth=0)
            ref = authors_entry(theirs, s, a)
            if ref and ref.get("wrmse_mean_at_iteration"):
                pts = sorted((int(i), v) for i, v in ref["wrmse_mean_at_iteration"].items())
                pts = [(i, v) for i, v in pts if i <= xmax]
                if pts:
                    ax.plot(*zip(*pts, strict=True), "o", mfc="none", color=colour, ms=5)
        ax.set_title(s)
        ax.set_xlabel("iteration")
        ax.set_xlim(0, xmax)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        handles = ax.get_legend_handles_labels()[0]
        if any(authors_entry(theirs, s, a) for a in algorithms):
            handles.append(
                Line2D(
                    [], [], marker="o", mfc="none", color="0.4", ls="none", label="authors' mean"
                )
            )
        if handles:
            ax.legend(handles=handles, fontsize=8)
    axes[0][0].set_ylabel("WRMSE")
    fitted_suptitle(
        fig,
        "Fig. 2: mean WRMSE ± sd over trials; a finished trial holds its last value; "
        "circles: the authors' means, in the colour of the algorithm",
        fontsize=9,
    )
    save(fig, path, dpi=120)
    plt.close(fig)
