"""deploy/netns.sh: a paper3 trial with every process in its own network namespace and
nftables dropping 20% of the UDP packets each robot receives.  Real loss: the gossip is
lost on the wire (nftables' counters and the robots' timeouts say so), the search still
finds every source, and nothing is left behind."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import time
import uuid
from pathlib import Path

import pytest
from paths import ROOT
from procs import ENV

pytestmark = [pytest.mark.netns]

NETNS = ROOT / "deploy" / "netns.sh"


def _why_not() -> str | None:
    """Why this machine cannot run the test, or None."""
    if shutil.which("ip") is None or shutil.which("nft") is None:
        return "needs ip (iproute2) and nft (nftables)"
    probe = f"dias-probe-{uuid.uuid4().hex[:6]}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"cannot make a network namespace here: {made.stderr.strip()}"
    try:
        rule = "add table inet probe"
        nft = subprocess.run(
            ["ip", "netns", "exec", probe, "nft", rule], capture_output=True, text=True
        )
        if nft.returncode != 0:
            return f"nft does not work in a namespace here: {nft.stderr.strip()}"
    finally:
        subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


WHY_NOT = _why_not()


def _assert_nothing_left(run: str) -> None:
    """No namespace of a netns.sh run and no process of ``run`` remain."""
    left = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert "-hub" not in left and "-r0" not in left, left
    procs = subprocess.run(["pgrep", "-f", f"--run {run}"], capture_output=True, text=True)
    assert procs.stdout.strip() == "", procs.stdout


def _paper3_trial_0(run: str, out: Path, *extra: str) -> list[str]:
    """The netns.sh command line of paper3 trial 0 as run ``run``, writing to ``out``."""
    return ["bash", str(NETNS), "--set", "paper3", "--trial", "0", "--run", run,
            "--out", str(out), *extra]  # fmt: skip


@pytest.mark.skipif(WHY_NOT is not None, reason=str(WHY_NOT))
def test_a_trial_across_namespaces_with_20_percent_udp_loss(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.run(
        _paper3_trial_0("netns-test", out, "--udp-loss", "20"),
        capture_output=True,
        text=True,
        timeout=300,
        env=ENV,
    )
    logs = "".join(f"--- {f.name}\n{f.read_text()}" for f in sorted((out / "logs").glob("*")))
    assert proc.returncode == 0, proc.stderr + logs
    result = json.loads((out / "result.json").read_text())
    assert result["all_found"] and not result["robots_lost"]
    drops = [int(n) for n in re.findall(r"packets (\d+)", (out / "drops.txt").read_text())]
    assert len(drops) == 3 and sum(drops) > 0  # nftables dropped UDP on the way in
    # the robots felt it: gossip that never came, waited out, and averaging left imperfect
    assert sum(c["timeouts"] for c in result["traffic"].values()) > 0
    assert result["consensus"]["c_k"]["remaining"] > 0.0
    # the seeded rule was off: every loss was the network's
    assert all(c["lost"] == 0 for c in result["traffic"].values())
    _assert_nothing_left("netns-test")


@pytest.mark.skipif(WHY_NOT is not None, reason=str(WHY_NOT))
def test_sigterm_mid_run_leaves_no_namespace_and_no_process(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        _paper3_trial_0("netns-term", out),
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    assert proc.stderr is not None
    for line in proc.stderr:  # the robots start right after this line
        if "robots in namespaces" in line:
            break
    time.sleep(2.0)
    proc.terminate()
    assert proc.wait(timeout=60) == 143
    time.sleep(1.0)
    _assert_nothing_left("netns-term")


def test_netns_refuses_bad_input_before_anything_starts(tmp_path: Path) -> None:
    for bad in (["--udp-loss", "150"], ["--udp-loss", "x"], ["--bogus"], ["--set", "nope"]):
        proc = subprocess.run(
            ["bash", str(NETNS), *bad, "--out", str(tmp_path / "x")],
            capture_output=True,
            text=True,
            timeout=60,
            env=ENV,
        )
        assert proc.returncode == 2, (bad, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1, (bad, proc.stderr)
        assert not (tmp_path / "x").exists()
