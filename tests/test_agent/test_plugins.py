"""A user's own source-seeking module: the documented example runs, and entry points load."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import pytest
from paths import ROOT

import agent.policies as registry
from agent.policies.dias import DiasPolicy

DOC = ROOT / "docs" / "plugins.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


def test_the_documented_example_plugs_into_dias_and_finds_sources(capsys) -> None:
    example, run = _python_blocks()[1:3]  # the first block is the protocol itself
    ns: dict = {}
    exec(example, ns)
    policy = ns["factory"]()
    assert isinstance(policy, DiasPolicy) and policy.seeker.name == "highest-mean"
    exec(run.replace('paper_trial("paper3", 0)', 'paper_trial("paper3", 0), max_iters=300'), ns)
    assert ns["result"]["iterations"] <= 300
    assert ns["result"]["all_found"] is True
    assert capsys.readouterr().out.startswith("True")


def test_entry_points_add_policies_lazily_and_never_shadow_builtins(monkeypatch) -> None:
    loaded: list[str] = []

    def ep(name: str) -> SimpleNamespace:
        def load():
            loaded.append(name)
            return lambda scenario=None: DiasPolicy()

        return SimpleNamespace(name=name, load=load)

    monkeypatch.setattr(registry, "entry_points", lambda group: [ep("mine"), ep("dias")])
    found = registry.installed_plugins()
    assert set(found) == {"mine"} and loaded == []  # nothing imported until asked for
    assert isinstance(found["mine"](None), DiasPolicy) and loaded == ["mine"]


def test_unknown_policy_names_the_choices() -> None:
    with pytest.raises(ValueError, match=r"unknown policy 'nope'.*dias_gmes"):
        registry.make_policy("nope")


BROKEN = '''
import numpy as np

from agent.policies.dias import DiasPolicy
from agent.policy import Decision


class Says(DiasPolicy):
    """DIAS, but decide() returns what the test put in ``answer``."""

    name = "says"

    def __init__(self, answer=None, coefficients="dias", **kw):
        super().__init__(**kw)
        self.answer, self.coefficients = answer, coefficients

    def local_coefficients(self, view, t):
        if self.coefficients == "dias":
            return super().local_coefficients(view, t)
        return self.coefficients

    def decide(self, view, t, averaged):
        return self.answer


def hunting(scenario=None):
    return Says(Decision("hunting"))


def nan_target(scenario=None):
    return Says(Decision("seeking", target=np.array([np.nan, 1.0])))


def not_a_decision(scenario=None):
    return Says(("seeking", (1.0, 1.0)))


def bad_gossip(scenario=None):
    return Says(Decision("sensing"), coefficients=[1.0, float("inf")])


def bad_sharing(scenario=None):
    policy = Says(Decision("sensing"))
    policy.share_samples = "some"
    return policy


def broken(scenario=None):
    raise RuntimeError("the factory fell over")
'''


@pytest.mark.parametrize(
    ("factory", "says"),
    [
        ("hunting", "policy 'says' in iteration 1: Decision mode 'hunting' is not one of"),
        ("nan_target", "policy 'says' in iteration 1: Decision target array([nan, 1.]) is not two"),
        ("not_a_decision", "decide() returned ('seeking', (1.0, 1.0)), not an agent.policy"),
        ("bad_gossip", "local_coefficients() must return None or a 1-d array of finite"),
        ("bad_sharing", "policy 'says': share_samples must be one of cell, all, got 'some'"),
        ("broken", "policy 'broken_policies:broken': its factory failed: the factory fell"),
        ("nowhere", "argument --policy: policy 'broken_policies:nowhere': broken_policies has"),
    ],
)
def test_a_policy_that_breaks_the_contract_is_one_line_and_exit_2(
    tmp_path: Path, monkeypatch, capsys, factory: str, says: str
) -> None:
    from dias.cli import sim_main

    (tmp_path / "broken_policies.py").write_text(BROKEN)
    monkeypatch.syspath_prepend(str(tmp_path))
    argv = ["--policy", f"broken_policies:{factory}", "--max-iters", "8", "--quiet"]
    code = sim_main([*argv, "--out", str(tmp_path / "out"), "--no-figure"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and says in err and "Traceback" not in err, err
    assert not (tmp_path / "out" / "result.json").exists()


def test_a_policy_that_never_seeks_is_told_why_it_declared_nothing(tmp_path, monkeypatch, capsys):
    from dias.cli import sim_main

    (tmp_path / "sensing_only.py").write_text(
        "from agent.policies.dias import DiasPolicy\n"
        "from agent.policy import Decision\n\n\n"
        "class SensingOnly(DiasPolicy):\n"
        "    name = 'sensing-only'\n\n"
        "    def decide(self, view, t, averaged):\n"
        "        d = super().decide(view, t, averaged)\n"
        "        return Decision('sensing', u=d.u) if d.mode == 'seeking' else d\n\n\n"
        "def factory(scenario=None):\n"
        "    return SensingOnly()\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    argv = ["--policy", "sensing_only:factory", "--max-iters", "40", "--quiet", "--no-figure"]
    assert sim_main([*argv, "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "found 0 of 3 sources" in out and "no robot was ever in mode 'seeking'" in out, out


@pytest.mark.processes
def test_the_documented_example_runs_from_a_module_path(tmp_path: Path) -> None:
    """docs/plugins.md's example saved as a file, run by dias-sim --policy MODULE:FACTORY in
    a real process, with nothing installed."""
    import json
    import os
    import subprocess
    import sys

    (tmp_path / "highest_mean.py").write_text(_python_blocks()[1])
    proc = subprocess.run(
        [Path(sys.executable).parent / "dias-sim", "--policy", "highest_mean:factory",
         "--max-iters", "300", "--out", str(tmp_path / "out"), "--no-figure", "--quiet"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(tmp_path)},
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    assert result["policy"] == "highest_mean:factory" and result["all_found"], proc.stdout
