"""The paper's scenario set (3, 5 and 7 sources), shipped as package data.

A trial pairs one source case with one robot start set:
``trial = len(robot_starts) * case + start``, matching the authors' scripts.
"""

from __future__ import annotations

import json
import numbers
from functools import lru_cache
from importlib import resources
from typing import Any

from fieldsim.models.gaussian import Source
from fieldsim.scenario import Scenario, ScenarioError

__all__ = ["PAPER_SETS", "authors_results", "n_trials", "paper_trial", "provenance"]

PAPER_SETS = ("paper3", "paper5", "paper7")
_GROUP = {"paper3": "3", "paper5": "5", "paper7": "7"}


def _read_json(filename: str) -> Any:
    return json.loads(resources.files("fieldsim").joinpath("data", filename).read_text("utf-8"))


@lru_cache(maxsize=1)
def _paper() -> dict[str, Any]:
    return _read_json("paper_scenarios.json")


def _group(set_name: str) -> dict[str, Any]:
    if set_name not in _GROUP:
        raise ScenarioError(
            f"unknown paper set {set_name!r}; expected one of {', '.join(PAPER_SETS)}"
        )
    return _paper()["scenarios"][_GROUP[set_name]]


def n_trials(set_name: str) -> int:
    """Number of trials in a set: source cases x robot start sets."""
    g = _group(set_name)
    return len(g["source_cases"]) * len(g["robot_starts"])


def paper_trial(set_name: str, trial: int) -> Scenario:
    """Scenario for one paper trial: case = trial // n_starts, start = trial % n_starts."""
    g = _group(set_name)
    total = n_trials(set_name)
    if isinstance(trial, bool) or not isinstance(trial, numbers.Integral):
        raise ScenarioError(f"trial must be an integer, got {trial!r}")
    trial = int(trial)
    if not 0 <= trial < total:
        raise ScenarioError(f"trial {trial} is out of range for {set_name} (0-{total - 1})")
    case, start = divmod(trial, len(g["robot_starts"]))
    positions = g["source_cases"][case]
    sources = tuple(
        Source(tuple(p), g["source_variances"][k], g["source_weights"][k])
        for k, p in enumerate(positions)
    )
    top = _paper()
    return Scenario(
        map=tuple(tuple(r) for r in top["map"]),
        noise_std=top["noise_std"],
        found_radius=top["found_radius"],
        sources=sources,
        robot_starts=tuple(tuple(p) for p in g["robot_starts"][start]),
        name=f"{set_name}/trial{trial:02d}",
    )


def provenance() -> str:
    """Where the paper scenario figures come from (repository, files, commit)."""
    return str(_paper()["provenance"])


def authors_results() -> dict[str, Any]:
    """The authors' recorded figures (parsed authors_results.json; a fresh copy each call)."""
    return _read_json("authors_results.json")
