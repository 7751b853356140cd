"""dias-study stop: the trade-off table from hand-made records, a short study end to end,
and bad input as one line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from dias.study import stop
from dias.study.cli import build_parser, main

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)


def _tasks(argv: list[str]):
    return stop.study_tasks(build_parser().parse_args(["stop", *argv]))


def test_the_table_counts_misses_caps_and_overruns_from_the_records() -> None:
    by_beta = _tasks(["--sets", "paper3,hard4", "--trials", "2", "--betas", "1,2"])
    assert sorted(by_beta) == [1.0, 2.0] and all(len(ts) == 4 for ts in by_beta.values())
    # the keys carry the confidence, so the two sweeps never share a record
    assert not {t.key for t in by_beta[1.0]} & {t.key for t in by_beta[2.0]}
    outcomes = {  # (stop iteration, sources missed then, overrun) per trial of beta 1
        ("paper3", 0): (90, 0, 50),
        ("paper3", 1): (80, 1, 30),  # stopped too early: a miss
        ("hard4", 0): (400, 2, 300),  # the cap, not a stop of its own
        ("hard4", 1): (120, 0, 20),
    }
    records = {
        t.key: {
            "stop": dict(zip(("at", "missed", "overrun"), outcomes[t.set, t.trial], strict=True))
        }
        for t in by_beta[1.0]
    }
    rows = {r.group: r for r in stop.summarise(by_beta, records, max_iters=400)}
    assert set(rows) == {"paper", "hard", "all"}
    assert (rows["paper"].missed, rows["paper"].capped, rows["paper"].trials) == (1, 0, 2)
    assert rows["paper"].stop_at == 85 and rows["paper"].overrun == 50  # clean trials only
    assert (rows["hard"].missed, rows["hard"].capped) == (0, 1)
    assert rows["hard"].stop_at == 120 and rows["hard"].overrun == 20
    assert rows["all"].miss_rate == pytest.approx(1 / 4)
    assert rows["all"].overrun == 35
    # beta 2 has no records yet: nothing to summarise for it
    assert all(r.beta == 1.0 for r in stop.summarise(by_beta, records, 400))
    # every trial at the cap: nothing stopped, so no stop iteration and no overrun to average
    capped = {t.key: {"stop": {"at": 400, "missed": 1, "overrun": 0}} for t in by_beta[1.0]}
    (everyone,) = [r for r in stop.summarise(by_beta, capped, 400) if r.group == "all"]
    assert everyone.capped == 4 and everyone.missed == 0
    assert math.isnan(everyone.stop_at) and math.isnan(everyone.overrun)


@pytest.mark.study
def test_a_short_study_writes_its_table_and_figure_then_resumes(capsys) -> None:
    argv = ["stop", "--sets", "paper3", "--trials", "1", "--betas", "2", "--max-iters", "300"]
    assert main([*argv, "--quiet", "--jobs", "1"]) == 0
    out = capsys.readouterr().out
    (rec,) = [json.loads(line) for line in Path("runs/stop/trials.jsonl").read_text().splitlines()]
    assert rec["key"]["settings"] == {"stop": "self"}  # stop_beta 2 is the default
    s = rec["stop"]
    assert s["rule"] == "self" and s["at"] < 300 and s["overrun"] == s["at"] - rec["iterations"]
    assert f"stop_beta=2 paper: {int(s['missed'] > 0)}/1 stopped with a source missed" in out
    assert "| 2 | paper | 1 |" in Path("runs/stop/stop.md").read_text()
    assert Path("runs/stop/stop.png").read_bytes().startswith(PNG)
    assert main([*argv, "--quiet"]) == 0  # all recorded: nothing runs again
    assert "dias-study: note: 1 of 1 trials already in" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--betas", "1,x"], "--betas must be a comma list of numbers"),
        (["--betas", "-1"], "--betas must be finite numbers >= 0"),
        (["--betas", "inf"], "--betas must be finite numbers >= 0"),
        (["--betas", ","], "--betas must be finite numbers >= 0"),
        (["--sets", "paper9"], "unknown 'paper9'"),
        (["--policy", "nope"], "unknown 'nope'"),
        (["--max-iters", "0"], "--max-iters must be >= 1"),
        (["-p", "stop_endgame=2"], "stop_endgame must be in [0, 1]"),
        (["-p", "stop_cover=nan"], "stop_cover"),
    ],
)
def test_bad_input_is_one_line_and_status_2(argv: list[str], message: str, capsys) -> None:
    assert main(["stop", *argv, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not Path("runs/stop/trials.jsonl").exists()
