"""A user's own source-seeking module: the documented example runs, and entry points load."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import pytest

import agent.policies as registry
from agent.policies.dias import DiasPolicy

DOC = Path(__file__).resolve().parents[1] / "docs" / "plugins.md"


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
