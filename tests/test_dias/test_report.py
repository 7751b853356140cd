"""dias-sim --record and dias-report: a recording alone gives the same result as the live run."""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from pathlib import Path

import pytest

from agent.runinfo import RunInputs, start_event
from agent.settings import Settings
from dias.cli import sim_main
from dias.mcaplog import McapLog, read_mcap
from dias.report import main as report_main
from swarm.wire.codec import decode, encode
from swarm.wire.messages import Message, run_event_info

ITERS = 15


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """One short in-process run of paper3 trial 0, recorded, then reported."""
    tmp = tmp_path_factory.mktemp("rec")
    rec, sim_out, rep_out = tmp / "run.mcap", tmp / "sim", tmp / "report"
    argv = ["--max-iters", str(ITERS), "--record", str(rec), "--out", str(sim_out)]
    assert sim_main([*argv, "--quiet", "--no-figure"]) == 0
    assert report_main([str(rec), "--out", str(rep_out), "--quiet"]) == 0
    return {
        "rec": rec,
        "tmp": tmp,
        "sim": json.loads((sim_out / "result.json").read_text()),
        "report": json.loads((rep_out / "result.json").read_text()),
        "png": rep_out / "run.png",
    }


def _without_wall(result: dict) -> dict:
    out = dict(result)
    out["timing"] = {k: v for k, v in result["timing"].items() if k != "wall_s"}
    return out


def test_report_equals_the_live_result(recorded: dict) -> None:
    sim, rep = recorded["sim"], recorded["report"]
    assert _without_wall(rep) == _without_wall(sim)  # every key but the wall time
    assert rep["iterations_run"] == ITERS and rep["decision_ms_median"] > 0
    assert 0 < rep["timing"]["wall_s"] < 60  # first to last message, from the log times
    assert recorded["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_async_run_whose_slowed_robot_ends_alone_reports_as_it_ran(tmp_path: Path) -> None:
    """swarm10 trial 0, robot 2 slowed 3x: the others finish first, and robot 2's last steps
    come iterations apart (lockstep's rule, one estimate every iteration, cut them)."""
    rec, sim_out, rep_out = tmp_path / "run.mcap", tmp_path / "sim", tmp_path / "report"
    argv = ["--set", "swarm10", "--sync", "async", "-p", "slowed=2:3", "--max-iters", "80"]
    assert sim_main([*argv, "--record", str(rec), "--out", str(sim_out), "--quiet"]) == 0
    assert report_main([str(rec), "--out", str(rep_out), "--quiet", "--no-figure"]) == 0
    sim = json.loads((sim_out / "result.json").read_text())
    rep = json.loads((rep_out / "result.json").read_text())
    lengths = [len(tr) for tr in sim["trajectories"]]
    assert lengths[2] == min(lengths) and sim["all_found"], lengths  # the premise
    for key in ("iterations", "trajectories", "modes", "sources", "wrmse"):
        assert rep[key] == sim[key], key


def test_recording_holds_every_published_message(recorded: dict) -> None:
    kinds: Counter[str] = Counter()
    gossip: defaultdict[tuple[int, int, int], set[int]] = defaultdict(set)  # (from, t, r) -> to
    finish = {}
    for topic, data, _, encoding in read_mcap(recorded["rec"]):
        if not topic.startswith("dias/"):  # the viewer's channels (tests/test_view_recording)
            continue
        assert encoding == "msgpack"
        msg = decode(data)
        kinds[msg.kind] += 1
        if msg.kind == "consensus":
            gossip[msg.sender, msg.t, msg.r].add(msg.to)
        if msg.kind == "run" and msg.body["event"] == "finish":
            finish[msg.sender] = run_event_info(msg)
        assert topic.startswith("dias/paper3-trial00-s0/")
    n = 3
    assert kinds == {
        "state": n * ITERS,
        "sources": n * ITERS,
        "estimate": n * ITERS,
        "samples": n * ITERS,  # one for all peers, every iteration (possibly empty)
        "consensus": sum(map(len, gossip.values())),  # to each neighbour (3: all of them)
        "run": 1 + n + n,  # scenario, a start and a finish per robot
    }
    assert len(gossip) == n * ITERS * Settings().consensus_rounds  # every robot, every round
    assert all(k[0] not in to for k, to in gossip.items())
    assert {i: f["iterations"] for i, f in finish.items()} == dict.fromkeys(range(n), ITERS)
    published = sum(f["stats"]["published"] for f in finish.values())
    assert published == kinds.total() - kinds["run"]


def test_invalid_messages_are_counted_and_skipped(recorded: dict, capsys) -> None:
    bad = recorded["tmp"] / "bad.mcap"
    with McapLog(bad) as log:
        for topic, data, t, encoding in read_mcap(recorded["rec"]):
            log.write(topic, data, t, encoding)
        log.write("dias/x/robot/0/state", b"\xc1 not msgpack", t)
        log.write("dias/x/robot/7/state", _state(sender=7), t)  # no robot 7 in this run
        log.write("dias/x/alive/0", b'{"alive": false}', t, "json")  # not scored, not counted
    capsys.readouterr()
    assert report_main([str(bad), "--out", str(recorded["tmp"] / "bad"), "--no-figure"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.endswith("; skipped 2 messages (forged 1, invalid 1)")  # run x is not this one
    result = json.loads((recorded["tmp"] / "bad" / "result.json").read_text())
    assert _without_wall(result) == _without_wall(recorded["sim"])


_STATE_BODY = {"position": (1.0, 1.0), "velocity": (0.0, 0.0), "mode": "warmup"}


def _state(sender: int = 0) -> bytes:
    return encode(Message("state", sender, 0, body=_STATE_BODY))


def _start() -> bytes:
    inputs = RunInputs(
        "dias", Settings(), max_iters=5, n_robots=1, seed=0, policy_params={"beta": 2.0}
    )
    msg = start_event(0, inputs)
    return encode(msg)


@pytest.mark.parametrize(
    "make, says",
    [
        (None, "no such file"),
        (lambda p: p.write_text("hello, not a recording\n"), "not an MCAP file"),
        (lambda p: p.write_bytes(b""), "not an MCAP file"),
        (lambda p: _mcap(p, [_state(), _start()]), "no scenario event"),
    ],
    ids=["missing", "text", "empty", "no-scenario"],
)
def test_bad_recording_is_one_line_and_exit_2(tmp_path: Path, capsys, make, says) -> None:
    path = tmp_path / "x.mcap"
    if make is not None:
        make(path)
    assert report_main([str(path), "--quiet"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("dias-report: error: ") and says in captured.err
    assert captured.err.count("\n") == 1
    assert not (tmp_path / "result.json").exists()


def test_truncated_recording_is_an_error_unless_readable(recorded: dict, tmp_path: Path) -> None:
    """A recorder killed hard leaves no footer: the complete chunks are still scored."""
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(recorded["rec"].read_bytes()[:-200])
    with pytest.raises(ValueError, match="truncated"):
        list(read_mcap(cut))
    notes: list[str] = []
    assert len(list(read_mcap(cut, on_truncated=notes.append))) > 0
    assert len(notes) == 1 and "truncated" in notes[0]


def _mcap(path: Path, payloads: list[bytes]) -> None:
    with McapLog(path) as log:
        for i, data in enumerate(payloads):
            log.write(f"dias/x/robot/0/m{i}", data, i + 1)


def test_run_inputs_round_trip_and_reject_what_a_robot_never_writes() -> None:
    from agent.params import tunables
    from agent.policies import make_policy
    from swarm.link.loss import LossModel

    inputs = RunInputs(
        "greedybo",
        Settings().with_overrides([("gp.max_iter", "7")]),
        max_iters=50,
        n_robots=4,
        seed=3,
        loss=LossModel(p=0.25, seed=9),
        policy_params=tunables(make_policy("greedybo", params=[("mpc.horizon", "12")])),
    )
    back = RunInputs.from_dict(json.loads(json.dumps(inputs.to_dict())))
    assert back == inputs and back.policy_params["mpc.horizon"] == 12
    for key, bad in [
        ("max_iters", 0),
        ("n_robots", True),
        ("seed", -1),
        ("policy", 7),
        ("policy_params", {"x" * 65: 1}),
        ("policy_params", {"a": {"nested": 1}}),
        ("policy_params", {str(i): i for i in range(300)}),
    ]:
        with pytest.raises((ValueError, TypeError)):
            RunInputs.from_dict({**inputs.to_dict(), key: bad})


def test_a_robot_is_missing_only_if_most_starters_say_so() -> None:
    """One robot's start event cannot make another missing: result.json's robots_missing
    takes what more than half of the robots that started with the agreed inputs named."""
    from agent.runinfo import missing_of
    from dias.report import _went_without

    inputs = RunInputs("dias", Settings(), 10, 3, 0)
    starts = {0: inputs, 2: inputs}
    assert _went_without({0: [1], 2: [1]}, starts, inputs) == {1}
    assert _went_without({0: [1], 2: []}, starts, inputs) == set()  # a tie is not a majority
    assert _went_without({0: [1], 1: [], 2: [1]}, {**starts, 1: inputs}, inputs) == {1}
    for bad in ([3], [True], "1", [0] * 4):
        with pytest.raises(ValueError):
            missing_of({"missing": bad}, 3)
    assert missing_of({}, 3) == [] and missing_of({"missing": [2, 2]}, 3) == [2]
