"""The named scenario sets, shipped as package data: the paper's and our hard ones.

- ``paper3``, ``paper5``, ``paper7``: the paper's 3, 5 and 7 sources
  (``data/paper_scenarios.json``, from the authors' scripts);
- ``hard4``, ``hard6``, ``hard8``: ours, not the paper's, 4, 6 and 8 sources with some
  close together and near an edge, the team starting in a corner
  (``data/hard_scenarios.json``, made by ``fieldsim.hard``);
- ``swarm6``, ``swarm10``, ``swarm50``: ours, larger teams whose neighbour graph is not
  complete, 6 robots and 8 sources on a 12 m map, 10 robots and 12 sources on a 14 m map
  (30 trials each), 50 robots and 30 sources on a 30 m map (10 trials), drawn by
  ``fieldsim.generate.random_scenario`` with trial t's seed t (a clustered start, sources
  at least 2 m apart and 1.5 m from the edges).

A trial pairs one source case (a map) with one robot start set:
``trial = n_starts * case + start``, matching the authors' scripts.
"""

from __future__ import annotations

import dataclasses
import json
import numbers
from functools import lru_cache
from importlib import resources
from typing import Any

from fieldsim.generate import random_scenario
from fieldsim.models.gaussian import Source
from fieldsim.scenario import Scenario, ScenarioError

__all__ = [
    "HARD_SETS",
    "PAPER_SETS",
    "SETS",
    "SET_HELP",
    "SWARM_SETS",
    "authors_results",
    "n_trials",
    "paper_trial",
    "provenance",
]

PAPER_SETS = ("paper3", "paper5", "paper7")
HARD_SETS = ("hard4", "hard6", "hard8")


@dataclasses.dataclass(frozen=True)
class Swarm:
    """A larger-team set: ``trials`` random maps of ``side`` m with ``sources`` sources,
    the ``robots`` starting within ``start_radius`` m of a random centre."""

    robots: int
    sources: int
    side: float
    trials: int = 30
    start_radius: float = 1.5


SWARMS = {
    "swarm6": Swarm(6, 8, 12.0),
    "swarm10": Swarm(10, 12, 14.0),
    "swarm50": Swarm(50, 30, 30.0, trials=10, start_radius=4.0),
}
"""Set name -> its team, map and trials (50 robots 0.5 m apart need more than 1.5 m)."""
SWARM_SETS = tuple(SWARMS)
SETS = PAPER_SETS + HARD_SETS + SWARM_SETS
SET_HELP = (
    f"{', '.join(PAPER_SETS)}: the paper's (3, 5 or 7 sources); {', '.join(HARD_SETS)}: "
    "ours, harder (4, 6 or 8 sources, two of them 1.5-2.2 m apart and one 0.8-1.3 m "
    f"from an edge, the team starting in a corner); {', '.join(SWARM_SETS)}: ours, "
    "6 robots and 8 sources, 10 and 12, or 50 and 30 on larger random maps"
)
"""The sets in a sentence, for --help texts."""

_FILE = {"paper": "paper_scenarios.json", "hard": "hard_scenarios.json"}


def _read_json(filename: str) -> Any:
    return json.loads(resources.files("fieldsim").joinpath("data", filename).read_text("utf-8"))


@lru_cache(maxsize=2)
def _data(kind: str) -> dict[str, Any]:
    return _read_json(_FILE[kind])


@lru_cache(maxsize=len(SETS))
def _cases(set_name: str) -> tuple[dict[str, Any], list[tuple[list[Source], list[Any]]]]:
    """The set's file, and its cases as (sources, robot start sets) each."""
    if set_name not in SETS:
        raise ScenarioError(f"unknown set {set_name!r}; expected one of {', '.join(SETS)}")
    if set_name in PAPER_SETS:
        top = _data("paper")
        g = top["scenarios"][set_name.removeprefix("paper")]
        cases = [
            (
                [
                    Source(tuple(p), g["source_variances"][k], g["source_weights"][k])
                    for k, p in enumerate(positions)
                ],
                g["robot_starts"],
            )
            for positions in g["source_cases"]
        ]
    else:
        top = _data("hard")
        cases = [
            (
                [Source(tuple(s["position"]), s["variance"], s["weight"]) for s in m["sources"]],
                m["robot_starts"],
            )
            for m in top["sets"][set_name]["maps"]
        ]
    return top, cases


def n_trials(set_name: str) -> int:
    """Number of trials in a set: source cases x robot start sets."""
    if set_name in SWARMS:
        return SWARMS[set_name].trials
    _, cases = _cases(set_name)
    return len(cases) * len(cases[0][1])


def paper_trial(set_name: str, trial: int) -> Scenario:
    """Scenario for one trial of any named set (paper or hard):
    case = trial // n_starts, start = trial % n_starts (a swarm set's trial is its seed)."""
    if set_name not in SETS:
        raise ScenarioError(f"unknown set {set_name!r}; expected one of {', '.join(SETS)}")
    total = n_trials(set_name)
    if isinstance(trial, bool) or not isinstance(trial, numbers.Integral):
        raise ScenarioError(f"trial must be an integer, got {trial!r}")
    trial = int(trial)
    if not 0 <= trial < total:
        raise ScenarioError(f"trial {trial} is out of range for {set_name} (0-{total - 1})")
    name = f"{set_name}/trial{trial:02d}"
    if set_name in SWARMS:
        team = SWARMS[set_name]
        drawn = random_scenario(
            team.sources, trial, team.robots, map_size=team.side, start_cluster=team.start_radius
        )
        return dataclasses.replace(drawn, name=name)
    top, cases = _cases(set_name)
    case, start = divmod(trial, len(cases[0][1]))
    sources, starts = cases[case]
    return Scenario(
        map=tuple(tuple(r) for r in top["map"]),
        noise_std=top["noise_std"],
        found_radius=top["found_radius"],
        sources=tuple(sources),
        robot_starts=tuple(tuple(p) for p in starts[start]),
        name=name,
    )


def provenance(set_name: str = "paper3") -> str:
    """Where a set's scenario figures come from (the paper's: repository, files, commit)."""
    if set_name in SWARMS:
        team = SWARMS[set_name]
        return (
            f"ours: fieldsim.generate.random_scenario({team.sources} sources, seed = trial, "
            f"{team.robots} robots, map_size={team.side:g}, start_cluster={team.start_radius:g})"
        )
    return str(_cases(set_name)[0]["provenance"])


def authors_results() -> dict[str, Any]:
    """The authors' recorded figures (parsed authors_results.json; a fresh copy each call)."""
    return _read_json("authors_results.json")
