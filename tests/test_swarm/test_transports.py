"""A new transport is one file: dias-agent runs on a backend outside the package tree.

tests/examples/solo_transport.py is a whole backend (a one-robot swarm whose field is
in process); ``dias-agent --transport solo_transport`` finds it on PYTHONPATH.  The same
brain over it must do exactly what it does in the in-process swarm (dias.sim).
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest
from paths import EXAMPLES

from dias.sim import simulate
from fieldsim import paper_trial
from swarm import plugins as plugins_module
from swarm import transports

pytestmark = [pytest.mark.processes]

BIN = Path(sys.executable).parent
ENV = {
    **os.environ,
    "PYTHONPATH": os.pathsep.join(filter(None, [str(EXAMPLES), os.environ.get("PYTHONPATH")])),
}
SOLO = ["--transport", "solo_transport", "--id", "0", "--robots", "1"]


def agent(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(BIN / "dias-agent"), *args], capture_output=True, text=True, timeout=120, env=ENV
    )


def test_a_transport_from_one_file_runs_the_same_brain_as_the_in_process_swarm() -> None:
    proc = agent(*SOLO, "--set", "paper3", "--trial", "0")
    assert proc.returncode == 0, proc.stderr
    sim = simulate(paper_trial("paper3", 0).with_robots(1))
    assert sim["all_found"]  # the whole run, not one cut short by the cap
    last = proc.stderr.strip().splitlines()[-1]
    assert f"finished after {sim['iterations']} iterations" in last, last
    known = ast.literal_eval(last.split("sources known: ")[1])
    assert known == [i for i, s in enumerate(sim["sources"]) if s["found_at"] is not None]


def test_the_backend_brings_its_own_options_and_a_bad_name_is_one_line() -> None:
    helped = agent("--transport", "solo_transport", "--help")
    assert helped.returncode == 0
    assert "--found-radius" in helped.stdout and "--zenoh-config" not in helped.stdout
    default = agent("--help")
    assert default.returncode == 0 and "--zenoh-config" in default.stdout
    assert "--transport NAME" in default.stdout
    wrong = agent("--transport", "solo_transport", "--id", "1", "--robots", "2")
    assert wrong.returncode == 2 and "swarm of one" in wrong.stderr
    unknown = agent("--transport", "no_such_transport", "--id", "0")
    assert unknown.returncode == 2 and unknown.stderr.count("\n") == 1
    assert "no transport 'no_such_transport'" in unknown.stderr


def test_names_resolve_built_in_then_plug_in_then_module_path(monkeypatch) -> None:
    assert transports.load("zenoh").__name__ == "swarm.transports.zenoh"
    assert "zenoh" in transports.builtin_names()
    monkeypatch.syspath_prepend(str(EXAMPLES))
    assert transports.load("solo_transport").__name__ == "solo_transport"
    plugins = [
        EntryPoint("solo", "solo_transport", transports.ENTRY_POINT_GROUP),
        EntryPoint("zenoh", "json", transports.ENTRY_POINT_GROUP),  # a built-in comes first
    ]
    monkeypatch.setattr(
        plugins_module, "entry_points", lambda group: [ep for ep in plugins if ep.group == group]
    )
    assert transports.load("solo").__name__ == "solo_transport"
    assert transports.load("zenoh").__name__ == "swarm.transports.zenoh"
    with pytest.raises(transports.TransportNotFound, match="not a transport backend"):
        transports.load("json")
    with pytest.raises(transports.TransportNotFound, match="no transport"):
        transports.load("no/such")
