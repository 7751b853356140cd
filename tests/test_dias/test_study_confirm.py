"""dias-study confirm: the field's rule against measured confirmation, from real trials."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dias.study.cli import main

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)


@pytest.mark.study
def test_a_short_study_compares_the_two_rules_end_to_end(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = ["confirm", "--sets", "paper3", "--trials", "1", "--max-iters", "150",
            "--jobs", "1", "--out", "study", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    md = Path("study/confirm.md").read_text()
    assert Path("study/confirm.png").read_bytes()[:8] == PNG
    records = [json.loads(line) for line in Path("study/trials.jsonl").read_text().splitlines()]
    field, measured = sorted(records, key=lambda r: r.get("declarations") is not None)
    # the premise: one trial each way, the measured one declaring by place, slower
    assert field["declarations"] is None and measured["declarations"]["total"] >= 3
    assert field["all_found"] and measured["all_found"]
    assert measured["iterations"] > field["iterations"]
    ratio = measured["iterations"] / field["iterations"]
    n = field["iterations"]
    assert f"| paper3 | field | 1 | 1 | {n:.1f} ({n:g}) | 1.00x |" in md
    assert f"| paper3 | measured | 1 | 1 | {measured['iterations']:.1f}" in md
    assert f"| {ratio:.2f}x | {measured['declarations']['total']} | 0 (0.0%) | 0 |" in md
    assert "confirmed by measured: all found in 1/1" in capsys.readouterr().out


@pytest.mark.parametrize("study", ["confirm", "stop", "loss"])
def test_every_study_runs_its_trials_where_runtime_says(study: str) -> None:
    """--runtime zenoh reaches each trial (stop and confirm once ran in process whatever it
    said)."""
    from dias.study import confirm, loss, stop
    from dias.study.cli import build_parser

    module = {"confirm": confirm, "stop": stop, "loss": loss}[study]
    argv = [study, "--sets", "paper3", "--trials", "1", "--runtime", "zenoh"]
    groups = module.study_tasks(build_parser().parse_args(argv))
    tasks = [t for ts in groups.values() for t in ts]
    assert tasks and {t.runtime for t in tasks} == {"zenoh"}
