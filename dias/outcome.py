"""How a run ended, in words: one phrase for dias-sim's and dias-report's summary line and
for the figure's title, so that they never tell different stories."""

from __future__ import annotations

from typing import Any


def outcome(result: dict[str, Any]) -> str:
    """What was found by when and, under ``--stop self``, when and how the swarm stopped."""
    total = len(result["sources"])
    found = [s["found_at"] for s in result["sources"] if s["found_at"] is not None]
    if result["all_found"]:
        text = f"all {total} sources found in {result['iterations']} iterations"
    else:
        text = f"found {len(found)} of {total} sources within {result['iterations_run']} iterations"
    stop = result.get("stop") or {}
    if stop.get("rule") != "self":
        return text
    last = f"last find {max(found)}" if found else "nothing found"
    if stop["at"] >= result.get("max_iters", float("inf")):
        return f"{text}; did not stop by itself within {stop['at']} ({last})"
    overrun = f", overrun {stop['overrun']}" if stop.get("overrun") is not None else ""
    return f"{text}; stopped by itself at {stop['at']} ({last}{overrun})"
