"""The dias-sim command line: one short real run, and every bad input is one clean line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from dias import cli
from dias.cli import sim_main
from fieldsim import paper_trial


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Run every test from tmp_path so a default --out can never litter the repo."""
    monkeypatch.chdir(tmp_path)


def test_short_run_writes_result_and_figure(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert sim_main(["--max-iters", "8", "--quiet", "--out", str(out)]) == 0
    stdout = capsys.readouterr().out.strip().splitlines()
    assert len(stdout) == 1
    assert stdout[0].startswith("dias on paper3/trial00 (3 robots, seed 0): ")
    assert "result.json" in stdout[0] and "run.png" in stdout[0]

    result = json.loads((out / "result.json").read_text(), parse_constant=pytest.fail)
    assert isinstance(result["iterations"], int)
    assert isinstance(result["all_found"], bool)
    assert result["found_rule"] == "authors"
    assert result["decision_ms_median"] > 0
    assert [len(tr) for tr in result["trajectories"]] == [9, 9, 9]
    assert (out / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_stop_self_is_a_flag_and_the_robots_stop_by_themselves(tmp_path: Path, capsys) -> None:
    """--stop self, as -p stop=self: result.json says who stopped the run, and when, and so
    does the summary line."""
    out = tmp_path / "run"
    args = ["--max-iters", "300", "--quiet", "--no-figure", "--policy", "dias_plus"]
    assert sim_main([*args, "--stop", "self", "--out", str(out)]) == 0
    result = json.loads((out / "result.json").read_text())
    assert result["settings"]["stop"] == "self" and result["stop"]["rule"] == "self"
    assert result["iterations"] < result["stop"]["at"] < 300  # past the last find, by itself
    at, last = result["stop"]["at"], result["iterations"]
    said = f"all 3 sources found in {last} iterations; stopped by itself at {at} (last find "
    assert f"{said}{last}, overrun {at - last})" in capsys.readouterr().out


def test_the_outcome_names_a_swarm_that_never_stopped_itself() -> None:
    from dias.outcome import outcome

    sources = [{"found_at": 12}, {"found_at": None}]
    ran = {"sources": sources, "all_found": False, "iterations_run": 300, "max_iters": 300}
    stop = {"rule": "self", "at": 300, "missed": 1, "overrun": 288}
    assert outcome({**ran, "stop": stop}) == (
        "found 1 of 2 sources within 300 iterations; did not stop by itself within 300 "
        "(last find 12)"
    )
    assert outcome({**ran, "stop": {**stop, "rule": "supervisor"}}) == (
        "found 1 of 2 sources within 300 iterations"
    )


def test_the_progress_line_counts_sources_and_gives_no_time_to_go(tmp_path, capsys) -> None:
    assert sim_main(["--max-iters", "60", "--out", str(tmp_path / "o"), "--no-figure"]) == 0
    last = capsys.readouterr().err.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith("paper3/trial00: iteration 37 (cap 60), 3 of 3 sources found ["), last
    assert "<" not in last and "%" not in last  # no remaining time, no share of the cap


@pytest.mark.processes
def test_help_in_a_real_process() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "dias.cli", "--help"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0
    assert "--random-sources" in proc.stdout and "examples:" in proc.stdout
    assert "gp." in proc.stdout


def _scenario_file(tmp_path: Path, **change) -> Path:
    data = paper_trial("paper3", 0).to_dict() | change
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return path


BAD = {
    "missing file": (lambda d: ["--scenario", str(d / "nope.json")], "nope.json"),
    "invalid JSON": (lambda d: ["--scenario", str(_write(d, "{"))], "invalid JSON"),
    "start off the map": (
        lambda d: ["--scenario", str(_scenario_file(d, robot_starts=[[1, 1], [12, 1]]))],
        "off the map",
    ),
    "trial out of range": (lambda d: ["--trial", "99"], "trial 99"),
    "unknown set": (lambda d: ["--set", "paper9"], "paper9"),
    "zero robots": (lambda d: ["--robots", "0"], "--robots must be in 1..128"),
    "negative robots": (lambda d: ["--robots", "-2"], "--robots must be in 1..128"),
    "too many robots": (lambda d: ["--random-sources", "3", "--robots", "1000"], "1..128"),
    "noise that overflows": (
        lambda d: ["--scenario", str(_scenario_file(d, noise_std=1e308))],
        "'noise_std' must be in [0, 1000]",
    ),
    "an integer of 401 digits": (
        lambda d: ["--scenario", str(_write(d, _scenario_text(found_radius="1" + "0" * 400)))],
        "integer of 401 digits",
    ),
    "an integer beyond the digit limit": (
        lambda d: ["--scenario", str(_write(d, _scenario_text(found_radius="1" + "0" * 5000)))],
        "invalid JSON",
    ),
    "JSON nested 100000 deep": (
        lambda d: ["--scenario", str(_write(d, "[" * 100_000 + "]" * 100_000))],
        "nested 100000 levels deep",
    ),
    "a name with a NUL byte": (
        lambda d: ["--scenario", str(_scenario_file(d, name="a\u0000b"))],
        "printable",
    ),
    "negative loss seed": (lambda d: ["--loss", "0.1", "--loss-seed", "-1"], "--loss-seed"),
    "robots not a number": (lambda d: ["--robots", "abc"], "--robots"),
    "more robots than starts": (lambda d: ["--robots", "9"], "robot starts"),
    "negative seed": (lambda d: ["--seed", "-1"], "--seed"),
    "max-iters < 1": (lambda d: ["--max-iters", "0"], "--max-iters"),
    "zero random sources": (lambda d: ["--random-sources", "0"], "--random-sources"),
    "a map size that is no number": (
        lambda d: ["--random-sources", "3", "--map-size", "nan"],
        "--map-size",
    ),
    "a negative map size": (lambda d: ["--random-sources", "3", "--map-size", "-5"], "--map-size"),
    "a map size without a random map": (lambda d: ["--map-size", "20"], "only applies"),
    "a start radius of zero": (
        lambda d: ["--random-sources", "3", "--start-radius", "0"],
        "--start-radius",
    ),
    "a team its start disc cannot hold": (
        lambda d: ["--random-sources", "3", "--robots", "50", "--map-size", "30"],
        "--start-radius",
    ),
    "trial with a file": (lambda d: ["--scenario", "x.json", "--trial", "1"], "--trial"),
    "unknown param": (lambda d: ["-p", "nope=1"], "nope"),
    "invalid param": (lambda d: ["--param", "gp.max_iter=lots"], "gp.max_iter"),
    "param out of range": (lambda d: ["-p", "beta=-1"], "beta"),
    "param without value": (lambda d: ["-p", "beta"], "name=value"),
    "out is a file": (lambda d: ["--out", str(_write(d, "x"))], "--out"),
    "unknown stop rule": (lambda d: ["--stop", "never"], "--stop"),
    "stop_endgame above 1": (lambda d: ["-p", "stop_endgame=1.5"], "stop_endgame"),
    "kill not ROBOT@T": (lambda d: ["--kill", "1"], "ROBOT@T"),
    "kill at iteration 0": (lambda d: ["--kill", "1@0"], "T >= 1"),
    "kill a robot the swarm lacks": (lambda d: ["--kill", "3@10"], "robots 0-2"),
    "kill past the cap": (lambda d: ["--kill", "1@50", "--max-iters", "50"], "after 50"),
    "kill one robot twice": (lambda d: ["--kill", "1@5", "--kill", "1@9"], "twice"),
    "restart a robot never killed": (lambda d: ["--restart", "1@20"], "needs --kill 1@T"),
    "restart before the kill": (lambda d: ["--kill", "1@20", "--restart", "1@20"], "T < 20"),
}


def _scenario_text(**change: object) -> str:
    """A scenario's JSON with ``change`` spliced in as raw JSON numbers (json.dumps cannot
    write an integer Python refuses to read back, so the text is built by hand)."""
    data = paper_trial("paper3", 0).to_dict()
    for key in change:
        data[key] = f"@{key}@"
    text = json.dumps(data)
    for key, value in change.items():
        text = text.replace(f'"@{key}@"', str(value))
    return text


def _write(d: Path, text: str) -> Path:
    path = d / "file.txt"
    path.write_text(text)
    return path


@pytest.mark.parametrize("case", BAD)
def test_bad_input_is_one_line_and_exit_2(case: str, tmp_path: Path, capsys) -> None:
    make_argv, needle = BAD[case]
    assert sim_main([*make_argv(tmp_path), "--quiet"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("dias-sim: error: ")
    assert needle in lines[0]
    assert "Traceback" not in captured.err + captured.out
    assert captured.out == ""


@pytest.mark.processes
def test_missing_file_in_a_real_process(tmp_path: Path) -> None:
    missing = tmp_path / "missing.json"
    proc = subprocess.run(
        [sys.executable, "-m", "dias.cli", "--scenario", str(missing)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"dias-sim: error: scenario file {missing}: not found"
    ]
    assert proc.stdout == ""


@pytest.mark.parametrize(
    ("error", "status", "message"),
    [
        (KeyboardInterrupt(), 130, "dias-sim: interrupted"),
        (OSError(28, "No space left on device"), 1, "run failed: [Errno 28] No space left"),
    ],
)
def test_runtime_failures(monkeypatch, capsys, tmp_path: Path, error, status, message) -> None:
    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(cli, "simulate_with_log", fail)
    assert sim_main(["--quiet", "--out", str(tmp_path / "o")]) == status
    captured = capsys.readouterr()
    assert len(captured.err.strip().splitlines()) == 1
    assert message in captured.err
    assert "Traceback" not in captured.err


def test_outputs_go_to_runs_only_outside_a_python_project(tmp_path: Path, monkeypatch) -> None:
    """Without --out: ./runs in a plain folder; in a project (a pyproject.toml there) the
    user's data folder, so that the project's next pip install does not take runs/ for a
    package."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    argv = ["--max-iters", "2", "--quiet", "--no-figure"]
    plain, project = tmp_path / "plain", tmp_path / "plug-in"
    for folder in (plain, project):
        folder.mkdir()
    (project / "pyproject.toml").write_text("[project]\nname = 'my-plug-in'\n")
    monkeypatch.chdir(plain)
    assert sim_main(argv) == 0
    assert (plain / "runs" / "paper3-trial00-s0" / "result.json").exists()
    monkeypatch.chdir(project)
    assert sim_main(argv) == 0
    assert not (project / "runs").exists()
    assert (tmp_path / "data" / "dias" / "runs" / "paper3-trial00-s0" / "result.json").exists()


def test_every_command_says_its_version(capsys) -> None:
    """--version comes with every tool's parser (swarm.cliutil.OneLineParser)."""
    from importlib.metadata import version

    from dias.study.cli import main as study_main

    assert sim_main(["--version"]) == 0
    assert study_main(["loss", "--version"]) == 0
    said = capsys.readouterr().out.splitlines()
    assert said == [f"dias-sim {version('dias')}", f"dias-study loss {version('dias')}"]


def test_a_recording_is_never_written_through_a_planted_link(tmp_path, capsys) -> None:
    victim, link = tmp_path / "victim", tmp_path / "run.mcap"
    victim.write_text("untouched\n")
    link.symlink_to(victim)
    argv = ["--max-iters", "2", "--record", str(link), "--out", str(tmp_path / "o"), "--quiet"]
    assert sim_main(argv) == 2
    err = capsys.readouterr().err
    assert "cannot write" in err and err.count("\n") == 1, err
    assert victim.read_text() == "untouched\n" and link.is_symlink()
