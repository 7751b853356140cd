"""The time a robot spends computing in one iteration, apart from its waits for peers
and for the field: what ``decision_ms`` reports, comparable across transports."""

from __future__ import annotations

import time


class ComputeClock:
    """Accumulates the time spent computing (not waiting) in one iteration."""

    def __init__(self) -> None:
        self.elapsed = 0.0
        self._start = 0.0

    def __enter__(self) -> ComputeClock:
        self._start = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.elapsed += time.perf_counter() - self._start
