"""Figures of a run, in the style of the paper's Fig. 3."""

from __future__ import annotations

import io
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.patheffects as pe
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D

from agent.estimate.grid import Grid
from agent.estimate.voronoi import cell_labels
from dias.outcome import outcome
from fieldsim.scenario import Scenario
from swarm.cliutil import write_new

COLOURS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def save(fig, path: Path, dpi: int) -> None:
    """``fig`` as a PNG at ``path``, a new file (swarm.cliutil.write_new: never written
    through a link planted there)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    write_new(path, buf.getvalue())


def _voronoi_edges(ax, grid: Grid, positions: dict[int, np.ndarray]) -> None:
    fine = Grid(grid.bounds, 300)
    labels = fine.as_image(cell_labels(fine, positions)).astype(float)
    levels = np.arange(len(positions) + 1) - 0.5 + min(positions)
    # white dashes on a dark outline: seen on the dark background and on the bright peaks
    lines = ax.contour(
        fine.xs, fine.ys, labels, levels=levels, colors="w", linestyles="--", linewidths=1.2
    )
    lines.set(path_effects=[pe.Stroke(linewidth=2.4, foreground="k"), pe.Normal()])


def fitted_suptitle(fig, text: str, fontsize: float = 11) -> None:
    """The figure's title wrapped to the figure's width (a long one was clipped on both
    sides): about 0.55 em a character."""
    chars = max(20, int(fig.get_size_inches()[0] * 72 / (0.55 * fontsize)))
    fig.suptitle("\n".join(textwrap.wrap(text, chars)), fontsize=fontsize)


def _key(robots: list, symbols: list) -> tuple[list, int]:
    """The legend's handles in two rows, the robots above the symbols (matplotlib fills a
    legend column by column), and its number of columns; past 10 robots, one entry."""
    if len(robots) > 10:
        robots = [Line2D([], [], color="0.5", label=f"robots 0-{len(robots) - 1}, a colour each")]
    ncol = max(len(robots), len(symbols))
    blank = Line2D([], [], alpha=0.0, label=" ")
    rows = [row + [blank] * (ncol - len(row)) for row in (robots, symbols)]
    return [h for pair in zip(*rows, strict=True) for h in pair], ncol


def run_figure(result: dict, scenario: Scenario, mean: np.ndarray, grid: Grid, path: Path) -> None:
    """True field with trajectories, cells and sources; the swarm's GP mean beside it."""
    truth = grid.as_image(scenario.field()(grid.points))
    est = grid.as_image(mean)
    vmax = max(float(truth.max()), float(est.max()))
    fig, axes = plt.subplots(1, 2, figsize=(11, 5), constrained_layout=True)
    extent = (*scenario.map[0], *scenario.map[1])
    for ax, img, title in (
        (axes[0], truth, "true field, trajectories and Voronoi cells"),
        (axes[1], est, "swarm GP mean (each robot's mean in its cell)"),
    ):
        im = ax.imshow(img, origin="lower", extent=extent, cmap="viridis", vmin=0, vmax=vmax)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal")
    fig.colorbar(im, ax=axes, shrink=0.8, label="concentration")
    ax = axes[0]
    final = {r: np.asarray(tr[-1]) for r, tr in enumerate(result["trajectories"])}
    _voronoi_edges(ax, grid, final)
    for r, tr in enumerate(result["trajectories"]):
        tr = np.asarray(tr)
        c = COLOURS[r % len(COLOURS)]
        ax.plot(tr[:, 0], tr[:, 1], "-", color=c, lw=1.2, label=f"robot {r}")
        ax.plot(*tr[0], "s", color=c, ms=6, mec="w")
        ax.plot(*tr[-1], "o", color=c, ms=6, mec="w")
    # white-on-black so the labels read on both the dark background and the bright peaks
    outline = [pe.withStroke(linewidth=2, foreground="k")]
    for axis in axes:
        for s in result["sources"]:
            found = s["found_at"] is not None
            axis.plot(
                *s["position"],
                "*",
                ms=14,
                mew=1.2,
                mec="k" if found else "r",
                mfc="w" if found else "none",
            )
            if found:
                axis.annotate(
                    f"it. {s['found_at']}",
                    s["position"],
                    xytext=(6, -12),
                    textcoords="offset points",
                    color="w",
                    fontsize=8,
                    path_effects=outline,
                )
        axis.set_xlim(scenario.map[0])
        axis.set_ylim(scenario.map[1])
    # the key sits under the maps so that it never hides a source or a path
    grey = {"color": "0.5", "ls": "none", "ms": 7}
    border = [pe.Stroke(linewidth=2.4, foreground="k"), pe.Normal()]
    symbols = [
        Line2D([], [], marker="s", mec="w", **grey, label="start"),
        Line2D([], [], marker="o", mec="w", **grey, label="end"),
        Line2D([], [], marker="*", ms=12, mfc="w", mec="k", ls="none", label="source found (t)"),
        Line2D([], [], marker="*", ms=12, mfc="none", mec="r", ls="none", label="source missed"),
        Line2D([], [], color="w", ls="--", lw=1.2, path_effects=border, label="final cells"),
    ]
    keys, ncol = _key(ax.get_legend_handles_labels()[0], symbols)
    fig.legend(handles=keys, loc="outside lower center", ncol=ncol, fontsize=8, frameon=False)
    fitted_suptitle(
        fig,
        f"{result.get('policy', 'dias')} on {scenario.name}: {outcome(result)} "
        f"(found rule: {result.get('found_rule', '?')}, seed {result.get('seed', '?')})",
    )
    save(fig, path, dpi=110)
    plt.close(fig)
