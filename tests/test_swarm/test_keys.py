"""swarm.wire.keys: a run name is one key chunk and one safe path component."""

from __future__ import annotations

import dataclasses

import pytest

from dias.sim import run_name
from fieldsim import paper_trial
from swarm.wire.keys import check_run_name


@pytest.mark.parametrize("name", ["demo", "local-4242", "paper3-trial00-s0", "a.b_c-1", "9" * 64])
def test_ordinary_run_names_pass(name: str) -> None:
    assert check_run_name(name) == name


@pytest.mark.parametrize(
    "name",
    [".", "..", ".hidden", "-rf", "_x", "a/b", "a*", "$x", "", "x" * 65, "a b", "é"],
)
def test_a_run_name_that_is_no_single_safe_path_component_or_key_chunk_is_refused(name) -> None:
    with pytest.raises(ValueError, match="starting with a letter or digit"):
        check_run_name(name)


def test_a_recording_s_run_name_is_always_valid_whatever_the_scenario_is_called() -> None:
    sc = paper_trial("paper3", 0)
    for name in ("..", "-x", "../../etc", "." * 80, "ok"):
        run = run_name(dataclasses.replace(sc, name=name), 0)
        assert check_run_name(run) == run and run.endswith("-s0")
