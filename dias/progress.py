"""What a person watching a run in a terminal sees: one progress bar and the lines that matter.

The bar counts iterations and sources found, with the cap shown but no ETA (a run ends when
every source is found, mostly long before its cap).  ``dias-sim`` feeds it from its own loop;
``dias-recorder --progress`` (and so ``deploy/local.sh``) from the frames and events of the
viewer's scene (:class:`SceneProgress`), so the numbers are those of the recording.
Iterations are counted from 1, as in result.json (docs/runtime.md).
"""

from __future__ import annotations

import shutil
import sys
from typing import TextIO

from tqdm import tqdm

from dias.view.scene import Event, Frame, Scene

BAR = "{desc}: iteration {n_fmt} (cap {total_fmt}){postfix} [{elapsed}, {rate_fmt}]"


class ProgressBar:
    """``NAME: iteration N (cap M), k of K sources found [elapsed, rate]`` on ``file``; lines
    printed through :meth:`line` go above it.  Without a terminal the bar is left out and only
    the lines are printed (a log file gets no carriage returns)."""

    def __init__(
        self, name: str, cap: int, sources: int, *, file: TextIO | None = None, bar: bool = True
    ) -> None:
        self.sources = sources
        self.file = file = file or sys.stderr
        size = shutil.get_terminal_size()
        self._bar = tqdm(
            total=cap,
            desc=name,
            unit="it",
            file=file,
            mininterval=0.5,
            disable=not bar,
            # a pty of unknown size reports 0 x 0, and tqdm then hides the bar
            ncols=size.columns,
            nrows=size.lines,
            leave=True,
            bar_format=BAR,
            postfix=f"0 of {sources} sources found",
        )

    def update(self, iterations: int, found: int) -> None:
        """``iterations`` done so far, ``found`` sources declared so far."""
        self._bar.set_postfix_str(f"{found} of {self.sources} sources found", refresh=False)
        self._bar.update(iterations - self._bar.n)

    def line(self, text: str) -> None:
        if self._bar.disable:
            print(text, file=self.file, flush=True)
        else:
            self._bar.write(text, file=self.file)

    def close(self) -> None:
        self._bar.refresh()
        self._bar.close()


class SceneProgress:
    """A :class:`ProgressBar` fed by a scene's frames and events (a Stream observer), with a
    line when the swarm has formed (every robot started), when a robot is lost or rejoins,
    and when the run is done."""

    def __init__(self, prog: str, *, file: TextIO | None = None, bar: bool | None = None) -> None:
        self.prog = prog
        self.file = file = file or sys.stderr
        self.bar_wanted = file.isatty() if bar is None else bar
        self.bar: ProgressBar | None = None
        self.started: set[int] = set()
        self.iterations = 0
        self.found = 0

    def __call__(self, scene: Scene, frames: list[Frame], events: list[Event]) -> None:
        s = scene.setting
        if s is not None and self.bar is None:
            n_sources = len(s.scenario.sources)
            name = s.scenario.name
            self.bar = ProgressBar(
                name, s.inputs.max_iters, n_sources, file=self.file, bar=self.bar_wanted
            )
        for e in events:
            self._event(scene, e)
        if frames and self.bar is not None:
            f = frames[-1]
            self.iterations, self.found = f.t + 1, len(f.declared)
            self.bar.update(self.iterations, self.found)

    def _event(self, scene: Scene, e: Event) -> None:
        s = scene.setting
        if e.kind == "start" and e.robot is not None and e.robot not in self.started:
            self.started.add(e.robot)  # once per robot: a restart or a repeat says nothing
            if s is not None and len(self.started) == s.inputs.n_robots:
                self._line(
                    f"swarm formed: {s.inputs.n_robots} robots ({s.inputs.policy}) on "
                    f"{s.scenario.name}, {len(s.scenario.sources)} sources to find"
                )
        elif e.kind in ("lost", "rejoin"):
            self._line(f"{e.name} {e.text}")

    def _line(self, text: str) -> None:
        if self.bar is not None:
            self.bar.line(f"{self.prog}: {text}")
        else:
            print(f"{self.prog}: {text}", file=self.file, flush=True)

    def close(self) -> None:
        """The run is over: the bar's last state, then a 'done' line."""
        if self.bar is None:
            return
        self.bar.close()
        self._line(
            f"done: {self.iterations} iterations, {self.found} of {self.bar.sources} sources found"
        )
