"""Our names for the paper's algorithms and sets beside the authors' recorded ones."""

from __future__ import annotations

from typing import Any

DISPLAY = {
    "dias": "DIAS",
    "dias_gmes": "DIAS_GMES",
    "dias_plus": "DIAS+",
    "doss": "DoSS",
    "gmes": "GMES",
    "greedybo": "GreedyBO",
    "oracle": "Oracle",
}
"""Our policy names -> the paper's (and authors_results') names; DIAS+ is ours, with no
authors' figures."""

AUTHORS_SET = {"paper3": "3 sources", "paper5": "5 sources", "paper7": "7 sources"}
"""Our paper sets -> authors_results' set names."""


def authors_entry(results: dict[str, Any], set_name: str, algorithm: str) -> dict | None:
    """The authors' figures for one of our algorithms on one of our sets, from
    ``authors_results()["results"]``; None where they recorded none."""
    return results.get(AUTHORS_SET.get(set_name, ""), {}).get(DISPLAY.get(algorithm, algorithm))


def authors_count(record: dict[str, Any]) -> int:
    """A trial's iterations as the authors counted them: their loop notices "all found" at
    the top of the next iteration and logs that one too, so a found trial counts the
    iteration of its last find plus one; a trial at the cap counts the cap, as theirs."""
    return int(record["iterations"]) + 1 if record["all_found"] else int(record["iterations"])
