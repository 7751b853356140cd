"""The clock a robot's phase deadlines run on: it stands still while the simulated world
(the field server) is away, so that a robot caught waiting for a restarting field is not
late for its peers, who are waiting for the field too.  A field restarted 1.5 s after a
kill once took longer than the 2 s a peer may cost the others per iteration on a loaded
machine, and the run diverged from the unbroken one."""

from __future__ import annotations

import time


class WorldClock:
    """``time.monotonic()`` less the time the world was away, each absence counted up to
    ``limit`` seconds (after which the robots give up on it anyway)."""

    def __init__(self, limit: float) -> None:
        self.limit = limit
        self._since: float | None = None  # when the world went away
        self._away = 0.0  # the earlier absences

    def away(self) -> None:
        if self._since is None:
            self._since = time.monotonic()

    def back(self) -> None:
        if self._since is not None:
            self._away += min(time.monotonic() - self._since, self.limit)
            self._since = None

    def __call__(self) -> float:
        now = time.monotonic()
        away = (
            self._away if self._since is None else self._away + min(now - self._since, self.limit)
        )
        return now - away
