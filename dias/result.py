"""The result object of a run (``result.json``), assembled in one place.

The in-process runner and ``dias-report`` (a recording) both build it here, so a run scored
live and the same run scored from its recording give the same object.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from agent.runinfo import RunInputs
from dias.metrics import RunLog
from fieldsim.scenario import Scenario
from swarm.cliutil import write_new

SCHEMA = "dias.result/1"


def assemble_result(log: RunLog, scenario: Scenario, inputs: RunInputs) -> dict[str, Any]:
    """The run's inputs followed by its scores (``log.result``) and how it stopped;
    ``scenario`` is the one the field served (with the settings' found radius).
    ``timing.wall_s`` is the caller's."""
    scores = log.result(scenario, inputs.max_iters)
    return {
        "schema": SCHEMA,
        "policy": inputs.policy,
        "policy_params": dict(inputs.policy_params),
        "scenario": {"name": scenario.name, **scenario.to_dict()},
        "seed": inputs.seed,
        "max_iters": inputs.max_iters,
        "found_rule": inputs.settings.found_rule,
        "loss": inputs.loss.to_dict(),
        "settings": inputs.settings.to_dict(),
        **scores,
        "stop": stop_summary(scores, inputs.settings.stop),
    }


def stop_summary(scores: dict[str, Any], rule: str) -> dict[str, Any]:
    """How the run ended: by which ``rule``, at which iteration, how many sources were
    still missing then, and how many iterations it ran past its last find."""
    found = [s["found_at"] for s in scores["sources"] if s["found_at"] is not None]
    return {
        "rule": rule,
        "at": scores["iterations_run"],
        "missed": len(scores["sources"]) - len(found),
        "overrun": scores["iterations_run"] - max(found) if found else None,
    }


def json_safe(x: Any) -> Any:
    """``x`` with NaN and infinities replaced by None, so that it dumps as strict JSON."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    return x


def write_outputs(
    result: dict[str, Any], log: RunLog, scenario: Scenario, out: Path, figure: bool = True
) -> list[Path]:
    """``out/result.json`` and, unless ``figure`` is off, ``out/run.png``; the paths written."""
    written = [out / "result.json"]
    text = json.dumps(json_safe(result), indent=1, allow_nan=False) + "\n"
    write_new(written[0], text.encode())
    if figure and log.iterations_run > 0:
        from dias.figures import run_figure  # matplotlib only when a figure is wanted

        written.append(out / "run.png")
        mean = log.stitched_mean(log.iterations_run - 1)
        run_figure(result, scenario, mean, log.grid, written[-1])
    return written
