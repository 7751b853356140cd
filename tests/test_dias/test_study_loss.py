"""dias-study loss: the grid, the table from hand-made records, a short study end to end
(whose disagreement has closed forms at loss 0 and 1 on three robots), and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dias.study import loss
from dias.study.cli import build_parser, main

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)


def _args(*argv: str):
    return build_parser().parse_args(["loss", *argv])


def test_the_grid_sweeps_loss_by_rounds_then_the_other_models_at_the_middle() -> None:
    points = loss.grid(_args("--losses", "0,0.2,0.5", "--rounds", "1,5,10"))
    indep = [(p.p, p.rounds) for p in points if p.model == "independent"]
    assert indep == [(p, r) for r in (1, 5, 10) for p in (0.0, 0.2, 0.5)]
    others = {p.model: p for p in points if p.model != "independent"}
    assert set(others) == {"kinds", "burst", "outage"}
    assert all(p.rounds == 5 for p in others.values())
    assert others["kinds"].p == 0.2 and others["burst"].p == 0.0
    # each point's trials carry its own loss rules and t_c, so no two share a key
    by_point = loss.study_tasks(_args("--sets", "paper3", "--trials", "2", "--rounds", "1,5"))
    keys = [t.key for ts in by_point.values() for t in ts]
    assert len(keys) == len(set(keys)) == 2 * len(by_point)
    outage = next(ts for p, ts in by_point.items() if p.model == "outage")[0]
    assert outage.loss.outage == (0, 1, 10, 40) and len(outage.loss.kinds) == 4


def test_the_table_is_made_from_the_records() -> None:
    by_point = loss.study_tasks(
        _args("--sets", "paper3", "--trials", "2", "--losses", "0,0.5", "--rounds", "5",
              "--models", "none")
    )  # fmt: skip
    lossless, lossy = (loss.Point("independent", p, 5) for p in (0.0, 0.5))
    assert list(by_point) == [lossless, lossy]

    def rec(iterations: int, found: bool, remaining: float, curve: list[float]) -> dict:
        part = {"before": 2.0, "after": 2.0 * remaining, "remaining": remaining}
        return {"iterations": iterations, "all_found": found, "wrmse": curve,
                "consensus": {"density": 0.5, "c_k": part, "I_k": part}}  # fmt: skip

    records = {
        by_point[lossless][0].key: rec(40, True, 0.0, [0.3] * 40),
        by_point[lossless][1].key: rec(60, True, 0.0, [0.2] * 60),
        by_point[lossy][0].key: rec(50, True, 0.4, [0.5] * 50),
        by_point[lossy][1].key: rec(200, False, 0.6, [0.4] * 200),
    }
    rows = loss.summarise(by_point, records, [20, 100])
    base, lost = rows
    assert (base.trials, base.found_all, base.iterations, base.vs_lossless) == (2, 2, 50, 1.0)
    assert (lost.found_all, lost.success, lost.iterations) == (1, 0.5, 125)
    assert lost.vs_lossless == 2.5 and lost.c_k == pytest.approx(0.5)
    assert lost.distance == pytest.approx(1.0) and lost.density == 0.5
    # WRMSE at 100: a run that ended at 50 is read at its last iteration
    assert base.wrmse == (0.25, 0.25) and lost.wrmse == (0.45, 0.45)
    text = loss.table_md(rows, "dias-study loss ...", [20, 100], 200)
    assert "| paper3 | independent 0.5 | 5 | 2 | 1 (50%) | 125.0 | 2.50 | 0.500 |" in text


@pytest.mark.study
def test_a_short_study_end_to_end_and_resumed(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["loss", "--sets", "paper3", "--trials", "1", "--losses", "0,1", "--rounds", "1",
            "--models", "none", "--max-iters", "15", "--wrmse-at", "10", "--jobs", "1",
            "--out", "study", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    md = Path("study/loss.md").read_text()
    assert Path("study/loss.png").read_bytes()[:8] == PNG
    # three robots, all neighbours: one round is the exact average, no message none at all
    assert "| paper3 | independent 0 | 1 | 1 |" in md and "| 0.000 | 0.000 |" in md
    assert "| paper3 | independent 1 | 1 | 1 |" in md and "| 1.000 | 1.000 |" in md
    assert "c_k disagreement left 0.000" in out and "c_k disagreement left 1.000" in out
    lines = Path("study/trials.jsonl").read_text().splitlines()
    assert len(lines) == 2 and json.loads(lines[1])["loss"]["p"] in (0.0, 1.0)
    assert main(argv) == 0
    assert "2 of 2 trials already in" in capsys.readouterr().err
    assert len(Path("study/trials.jsonl").read_text().splitlines()) == 2


@pytest.mark.parametrize(
    "bad",
    [
        ["--losses", "0,1.5"],
        ["--losses", "x"],
        ["--rounds", "0"],
        ["--models", "solar"],
        ["--wrmse-at", "0"],
        ["--sets", "nope"],
        ["--trials", "0"],
        ["--max-iters", "-5"],
    ],
)
def test_bad_input_is_one_line_and_exit_2(bad: list[str], capsys) -> None:
    assert main(["loss", *bad, "--out", "x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("dias-study"), err
    assert bad[0] in err[0]  # the option at fault is the one named
