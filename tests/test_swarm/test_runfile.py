"""The run file (swarm.runfile) and --config: what each command takes from it, flags given
overriding it, paths relative to it, and every malformed file a one-line error, exit 2."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from agent.process import main as agent_main
from swarm import runfile
from swarm.cliutil import expand, merge
from swarm.net.lifetime import RunEnd

FILE = """run = "demo"
out = "out"
certs = "certs"
[scenario]
set = "paper3"
trial = 2
seed = 4
[algorithm]
policy = "dias"
params = { beta = 3, found_radius = 0.3 }
[swarm]
start_timeout = 12
min_robots = 2
grace = 3
[field]
host = "base"
listen = ["tls/10.0.0.1:7447"]
[robots]
mode = "client"
connect = ["tls/10.0.0.1:7447"]
args = ["--period", "0.5"]
[[robot]]
id = 1
host = "east"
connect = ["tls/10.0.1.1:7447"]
args = ["--best-effort-gossip"]
[[router]]
name = "hub"
host = "base"
listen = ["tls/10.0.0.1:7448"]
"""


def _file(tmp_path: Path, text: str = FILE) -> Path:
    path = tmp_path / "run.toml"
    path.write_text(text)
    return path


def test_each_command_takes_its_part_with_paths_relative_to_the_file(tmp_path: Path) -> None:
    rf = runfile.load(_file(tmp_path))
    (tmp_path / "certs" / "hosts" / "east").mkdir(parents=True)
    agent = rf.for_agent(1)
    assert agent[:2] == ["--run", "demo"]
    assert "--min-robots" in agent and agent[agent.index("--min-robots") + 1] == "2"
    assert agent[agent.index("-p") : agent.index("-p") + 2] == ["-p", "beta=3"]
    # robot 1's own connect replaces the common one; args add up, common first
    assert agent.count("--connect") == 1 and "tls/10.0.1.1:7447" in agent
    assert agent[-3:] == ["--period", "0.5", "--best-effort-gossip"]
    assert agent[agent.index("--certs") + 1] == str(tmp_path / "certs" / "hosts" / "east")
    robot0 = rf.for_agent(0)  # no bundle for its host: the whole folder
    assert robot0[robot0.index("--certs") + 1] == str(tmp_path / "certs")
    field = rf.for_field()
    assert field[field.index("--found-radius") + 1] == "0.3" and "--grace" in field
    assert "--policy" not in field and "--min-robots" not in field
    assert rf.for_recorder()[2:4] == ["--out", str(tmp_path / "out" / "run.mcap")]
    router = rf.for_router("hub")
    assert router[router.index("--listen") + 1] == "tls/10.0.0.1:7448"
    assert router[router.index("--grace") + 1] == "3" and "--mode" not in router
    assert rf.hosts(3) == ["base", "local", "east"]
    with pytest.raises(runfile.RunFileError, match="no \\[\\[router\\]\\] 'nope'"):
        rf.for_router("nope")


def test_flags_given_override_the_file_and_p_adds_to_it() -> None:
    tokens = ["--set", "paper3", "--trial", "2", "--seed", "4", "-p", "beta=3", "--connect", "a"]
    assert merge(tokens, ["--seed", "9"]) == [
        "--set", "paper3", "--trial", "2", "-p", "beta=3", "--connect", "a", "--seed", "9"
    ]  # fmt: skip
    # a scenario of another kind drops the file's set and trial; --trial alone keeps the set
    assert merge(tokens, ["--scenario", "f.json"])[:2] == ["--seed", "4"]
    assert merge(tokens, ["--trial", "5"])[:2] == ["--set", "paper3"]
    assert merge(tokens, ["-p", "beta=4"])[-4:] == ["--connect", "a", "-p", "beta=4"]
    assert merge(tokens, ["--connect=b"]).count("--connect") == 0


def test_a_command_line_with_config_reads_the_file(tmp_path: Path) -> None:
    path = _file(tmp_path)
    argv = expand(
        ["--config", str(path), "--id", "0", "--seed", "1"], lambda rf, a: rf.for_agent(0)
    )
    assert argv[-4:] == ["--id", "0", "--seed", "1"] and "--config" not in argv
    assert argv.count("--seed") == 1 and argv[argv.index("--trial") + 1] == "2"


@pytest.mark.parametrize(
    "text, says",
    [
        ("run = [", "not TOML"),
        ('nope = 1\nrun = "x"', "unknown key 'nope'"),
        ("[scenario]\nsett = 'paper3'", "[scenario]: unknown key 'sett'"),
        ("[swarm]\nstart_timeout = [1]", "must be a string or a number"),
        ("[[robot]]\nid = -1", "id must be an integer"),
        ("[[robot]]\nid = 1\n[[robot]]\nid = 1", "id 1 appears twice"),
        ("[[router]]\nname = 'Hub!'", "name must be 1-32"),
        ("[field]\nlisten = 'tls/x:1'", "listen must be a list of strings"),
        ("[field]\nhost = '../x'", "host must be a plain name"),
        ("[hosts.base]\nprefix = 'ip'", "prefix must be a list of strings"),
        ("insecure = 'yes'", "insecure must be true or false"),
        ("[algorithm]\nparams = { beta = [1] }", "params.beta must be"),
    ],
)
def test_a_bad_file_is_one_line_and_exit_2(tmp_path: Path, capsys, text: str, says: str) -> None:
    path = _file(tmp_path, text)
    assert agent_main(["--config", str(path), "--id", "0", "--check"]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1 and str(path) in err, err


def test_values_are_checked_as_on_a_command_line(tmp_path: Path, capsys) -> None:
    path = _file(tmp_path, 'run = "demo"\n[swarm]\nstart_timeout = "nan"\n')
    assert agent_main(["--config", str(path), "--id", "0", "--check"]) == 2
    assert "--start-timeout" in capsys.readouterr().err
    assert agent_main(["--config", str(tmp_path / "missing.toml"), "--id", "0"]) == 2
    assert "cannot read" in capsys.readouterr().err
    big = _file(tmp_path, "#" * (runfile.MAX_BYTES + 1))
    assert agent_main(["--config", str(big), "--id", "0"]) == 2
    assert "larger than" in capsys.readouterr().err


def test_the_helpers_stop_grace_seconds_after_the_last_robot_unless_one_comes_back() -> None:
    async def scenario() -> list[float]:
        loop = asyncio.get_running_loop()
        stop = asyncio.Event()
        end = RunEnd(stop, grace=0.2)
        t0 = loop.time()
        end.robot(0, True)
        end.robot(0, False)  # gone: the timer runs
        await asyncio.sleep(0.1)
        end.robot(0, True)  # back within the grace: no stop
        await asyncio.sleep(0.3)
        assert not stop.is_set()
        end.robot(0, False)
        await asyncio.wait_for(stop.wait(), 2)
        stayed = RunEnd(asyncio.Event(), grace=0.0, stay=True)
        stayed.robot(1, True)
        stayed.robot(1, False)
        await asyncio.sleep(0.05)
        assert not stayed.stop.is_set()
        return [loop.time() - t0]

    (took,) = asyncio.run(scenario())
    assert took >= 0.6


def test_a_sweep_takes_the_files_policy_and_settings_and_refuses_what_it_cannot(
    tmp_path: Path,
) -> None:
    text = (
        '[scenario]\nseed = 2\n[algorithm]\npolicy = "greedybo"\nmax_iters = 30\n'
        'stop = "self"\nparams = { timeout = 4 }\n'
    )
    rf = runfile.load(_file(tmp_path, text))
    settings = ["-p", "stop=self", "--seed", "2", "--max-iters", "30", "-p", "timeout=4"]
    assert rf.for_bench() == ["--algorithms", "greedybo", *settings]
    assert rf.for_study() == ["--policy", "greedybo", *settings]
    with_preset = runfile.load(_file(tmp_path, text + 'preset = "authors"\n'))
    assert "--preset" in with_preset.for_bench()
    with pytest.raises(runfile.RunFileError, match="takes no \\[algorithm\\] preset"):
        with_preset.for_study()
