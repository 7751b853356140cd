"""dias-bench: a short benchmark end to end, resuming it, and every bad input as one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dias.bench import runner, tasks
from dias.bench.cli import main
from fieldsim import paper_trial, random_scenario
from swarm.cliutil import UsageError

PNG = b"\x89PNG\r\n\x1a\n"
REQUIRED = {
    "key",
    "algorithm",
    "set",
    "trial",
    "seed",
    "iterations",
    "all_found",
    "wrmse",
    "decision_ms_median",
    "wall_s",
    "found_rule",
}
SHORT = ["--algorithms", "dias", "--sets", "paper3", "--trials", "2", "--max-iters", "60"]


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Run every test from tmp_path so a default --out can never litter the repo."""
    monkeypatch.chdir(tmp_path)


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def _no_runs(monkeypatch: pytest.MonkeyPatch) -> list:
    """Make run_one record its calls and fail instead of running (--jobs 1 runs in process)."""
    calls: list = []

    def stub(task: tasks.Task) -> dict:
        calls.append(task)
        raise RuntimeError("stub")

    monkeypatch.setattr(runner, "run_one", stub)
    return calls


def test_quick_means_three_trials_of_each_set_and_300_iterations_unless_given() -> None:
    from agent.policies import POLICIES
    from dias.bench.cli import build_parser

    tasks_, max_iters, _ = tasks.make_tasks(build_parser().parse_args(["--quick"]))
    assert max_iters == 300 and all(t.max_iters == 300 for t in tasks_)
    assert sorted({(t.algorithm, t.set, t.trial) for t in tasks_}) == sorted(
        (a, s, t) for a in POLICIES for s in ("paper3", "paper5", "paper7") for t in range(3)
    )
    given = ["--quick", "--trials", "1", "--max-iters", "40"]
    tasks_, max_iters, _ = tasks.make_tasks(build_parser().parse_args(given))
    assert max_iters == 40 and len(tasks_) == 3 * len(POLICIES)


@pytest.mark.study
def test_quick_benchmark_runs_every_algorithm_on_every_paper_set(tmp_path: Path) -> None:
    """``--quick`` end to end on one trial of each set, cut to 40 iterations (the whole
    --quick, 54 trials of up to 300 iterations, took 217 s of the suite): every algorithm
    on every set, the table beside the authors' figures, the CSV and the figure."""
    from agent.policies import POLICIES

    out = tmp_path / "q"
    argv = ["--quick", "--trials", "1", "--max-iters", "40", "--quiet", "--jobs", "2"]
    assert main([*argv, "--out", str(out)]) == 0
    records = [json.loads(line) for line in _lines(out / "trials.jsonl")]
    assert {(r["algorithm"], r["set"]) for r in records} == {
        (a, s) for a in POLICIES for s in ("paper3", "paper5", "paper7")
    }
    assert len(records) == 3 * len(POLICIES)
    assert all(1 <= r["iterations"] <= 40 for r in records)
    oracle = [r for r in records if r["algorithm"] == "oracle" and r["set"] == "paper3"]
    assert all(r["all_found"] for r in oracle)
    table = (out / "table.md").read_text()
    for name in POLICIES:
        assert f"| {name} |" in table
    assert "171.6 ± 77.0" in table  # the authors' GMES on 3 sources, side by side
    rows = [line.split(",") for line in _lines(out / "iterations.csv")[1:]]
    assert [row[:3] for row in rows] == [  # by set, then algorithm, then trial
        [a, s, "0"] for s in ("paper3", "paper5", "paper7") for a in POLICIES
    ]
    assert (out / "fig2.png").read_bytes()[:8] == PNG


@pytest.mark.study
def test_short_benchmark_writes_records_table_and_figure_then_resumes(
    tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "b"
    assert main([*SHORT, "--jobs", "2", "--quiet", "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    assert "| dias |" in stdout and "paper3" in stdout

    records = [json.loads(line) for line in _lines(out / "trials.jsonl")]
    assert len(records) == 2
    for r in records:
        assert r.keys() >= REQUIRED
        assert r["key"]["algorithm"] == "dias" and r["key"]["max_iters"] == 60
        assert isinstance(r["wrmse"], list) and r["wrmse"]
        assert 1 <= r["iterations"] <= 60
    assert sorted(r["trial"] for r in records) == [0, 1]
    table = (out / "table.md").read_text()
    assert "paper3" in table and "dias" in table and "50.3 ± 9.8" in table  # the authors' DIAS
    assert table.startswith("# ") and "`dias-bench --algorithms dias" in table
    assert (out / "fig2.png").read_bytes()[:8] == PNG
    rows = _lines(out / "iterations.csv")
    assert rows[0] == "algorithm,set,trial,iterations,all_found,wall_s"
    by_trial = {r["trial"]: r for r in records}
    assert [row.split(",")[:5] for row in rows[1:]] == [
        ["dias", "paper3", str(t), str(by_trial[t]["iterations"]), str(by_trial[t]["all_found"])]
        for t in (0, 1)
    ]

    # the same inputs again: nothing runs, nothing is appended
    before = (out / "trials.jsonl").read_bytes()
    calls = _no_runs(monkeypatch)
    assert main([*SHORT, "--jobs", "1", "--quiet", "--out", str(out)]) == 0
    assert calls == []
    assert (out / "trials.jsonl").read_bytes() == before
    assert "2 of 2 trials already" in capsys.readouterr().err

    # a crash left half a line: it is ignored, and the next record starts on its own line
    (out / "trials.jsonl").write_bytes(before + b'{"key": {"algorithm": "di')
    assert main([*SHORT, "--jobs", "1", "--quiet", "--out", str(out)]) == 0
    assert calls == []
    assert "ignored 1 unreadable line" in capsys.readouterr().err

    # another setting is another key: those trials run (here they fail: status 1, one line)
    assert main([*SHORT, "--jobs", "1", "--quiet", "--out", str(out), "-p", "beta=3"]) == 1
    assert [c.params for c in calls] == [(("beta", "3"),)] * 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1:] == [
        "dias-bench: error: 2 trial(s) failed to run (first: dias on paper3/trial00: "
        "stub); rerun to retry them"
    ]
    assert (out / "trials.jsonl").read_bytes().startswith(before)
    assert len(_lines(out / "trials.jsonl")) == 3  # the two records and the closed-off half line


def test_keys_ignore_how_a_setting_is_spelled(capsys) -> None:
    sc = paper_trial("paper3", 0)

    def keyed(*items: str) -> dict:
        return tasks.split_overrides(list(items), ["dias", "greedybo"], sc).keyed

    assert keyed("beta=2") == {"dias": {}, "greedybo": {}}
    assert keyed("beta=3") == keyed("beta=3.0") == {"dias": {"beta": 3.0}, "greedybo": {}}
    assert "-p beta applies to dias only" in capsys.readouterr().err
    both = keyed("timeout=7", "mpc.horizon=12")  # a robot setting, and a name both policies have
    assert both == {a: {"timeout": 7.0, "mpc.horizon": 12} for a in ("dias", "greedybo")}
    with pytest.raises(UsageError, match="no algorithm of this benchmark has a parameter 'ucb'"):
        keyed("ucb=1")
    assert tasks.parse_trials("5") == (0, 5)
    assert tasks.parse_trials("3-7") == (3, 8)


def test_scenario_dir_runs_every_file_as_one_set(tmp_path: Path, capsys) -> None:
    maps = tmp_path / "maps"
    maps.mkdir()
    for seed in (1, 2):
        random_scenario(3, seed).save(maps / f"m{seed}.json")
    (maps / "notes.txt").write_text("not a scenario")
    out = tmp_path / "b"
    args = ["--scenario-dir", str(maps), "--algorithms", "dias", "--max-iters", "15"]
    assert main([*args, "--jobs", "1", "--quiet", "--no-figure", "--out", str(out)]) == 0
    records = [json.loads(line) for line in _lines(out / "trials.jsonl")]
    assert [(r["set"], r["trial"]) for r in records] == [("maps", 0), ("maps", 1)]
    assert "| algorithm | maps |" in (out / "table.md").read_text()
    assert not (out / "fig2.png").exists()
    assert "| dias |" in capsys.readouterr().out


def test_trials_beyond_a_set_are_capped_with_a_note(
    tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    maps = tmp_path / "maps"
    maps.mkdir()
    random_scenario(3, 1).save(maps / "m.json")
    calls = _no_runs(monkeypatch)
    assert (
        main(["--scenario-dir", str(maps), "--trials", "5", "--algorithms", "dias", "--jobs", "1"])
        == 1
    )
    assert len(calls) == 1
    assert "maps has 1 trials (0-0); running 1 of them" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--algorithms", "dias,nope"], "--algorithms: unknown 'nope'"),
        (["--sets", "paper9"], "--sets: unknown 'paper9'"),
        (["--sets", ""], "--sets is empty"),
        (["--trials", "0"], "--trials must be >= 1"),
        (["--trials", "x"], "--trials must be N or A-B"),
        (["--trials", "5-2"], "the range is empty"),
        (["--trials", "100-200", "--sets", "paper3"], "no set has trials in that range"),
        (["--jobs", "0"], "--jobs must be >= 1"),
        (["--max-iters", "0"], "--max-iters must be >= 1"),
        (["-p", "nope=1"], "--param: no algorithm of this benchmark has a parameter 'nope'"),
        (["--scenario-dir", "empty"], "has no *.json scenario files"),
        (["--scenario-dir", "missing"], "is not a directory"),
        (["--scenario-dir", "bad"], "invalid JSON"),
        (["--out", "afile"], "exists and is not a directory"),
    ],
)
def test_bad_input_is_one_line_and_status_2(
    tmp_path: Path, capsys, argv: list[str], message: str
) -> None:
    (tmp_path / "empty").mkdir()
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "x.json").write_text("{")
    (tmp_path / "afile").write_text("")
    assert main([*argv, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("dias-bench: error: ") and message in err[0], err[0]
    assert not (tmp_path / "runs").exists()
