"""A run across hosts that cannot all reach each other: 3 robots on two /24 networks with no
IP forwarding between them, in network namespaces, joined only by Zenoh routers
(dias-router) with mutual TLS, started from one run file by dias-launch.  The search ends
as dias-sim's does.  Each test first checks its premise: the networks really are apart."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import uuid
from pathlib import Path

import numpy as np
import pytest
from netns_hosts import Hosts, why_not
from procs import BIN, ENV, make_certs, run_file

from swarm import runfile
from swarm.ports import free_ports

pytestmark = [pytest.mark.netns]

WHY_NOT = why_not()
needs_netns = pytest.mark.skipif(WHY_NOT is not None, reason=str(WHY_NOT))
PORT = 7447


def _certs(tmp: Path, routers: str, bundles: dict[str, str]) -> Path:
    flags = [f"--bundle={h}={ids}" for h, ids in bundles.items()]
    return make_certs(tmp / "certs", "--routers", routers, *flags)


def _toml(value: object) -> str:
    return json.dumps(value)  # a JSON string or list of strings is TOML too


def _run_file(tmp: Path, run: str, hosts: Hosts | None, body: str, certs: Path) -> Path:
    prefixes = ""
    if hosts is not None:
        for name in ("base", "east", "west", "gwe", "gww"):
            prefixes += f"[hosts.{name}]\nprefix = {_toml(hosts.exec(name))}\n"
    return run_file(tmp, run, f"[swarm]\nstart_timeout = 30\n{prefixes}\n{body}\n", certs)


ROBOTS = f"""[robots]
mode = "client"
[[robot]]
id = 0
host = "east"
connect = ["tls/10.66.0.254:{PORT}"]
[[robot]]
id = 1
host = "east"
connect = ["tls/10.66.0.254:{PORT}"]
[[robot]]
id = 2
host = "west"
connect = ["tls/10.67.0.254:{PORT}"]
"""
"""Robots 0 and 1 on the east network, robot 2 on the west one: clients of the router on
their own (10.66.0.254, 10.67.0.254)."""

ONE_ROUTER = (
    f"""
[[router]]
name = "hub"
host = "base"
listen = ["tls/10.66.0.254:{PORT}", "tls/10.67.0.254:{PORT}"]
[field]
host = "base"
mode = "client"
connect = ["tls/10.66.0.254:{PORT}"]
[recorder]
host = "base"
mode = "client"
connect = ["tls/10.66.0.254:{PORT}"]
"""
    + ROBOTS
)
ONE_ROUTER_BUNDLES = {
    "base": "router-hub,field,supervisor",
    "east": "robot-0,robot-1",
    "west": "robot-2",
}


def _two_networks(h: Hosts) -> None:
    h.network("a", "10.66.0")
    h.network("b", "10.67.0")
    h.host("base", a=254, b=254)
    h.host("east", a=2)
    h.host("west", b=2)
    # the premise: each side reaches the router, and not the other side
    assert h.reaches("east", "10.66.0.254", PORT) and h.reaches("west", "10.67.0.254", PORT)
    assert not h.reaches("east", "10.67.0.2", PORT) and not h.reaches("west", "10.66.0.2", PORT)
    assert not h.reaches("east", "10.67.0.254", PORT)


_SIMULATED: dict[str, dict] = {}


def _sim(path: Path, out: Path) -> dict:
    """``dias-sim --config`` on the run file: the in-process swarm's result for its scenario
    and algorithm (the same for every file of this module, so made once)."""
    rf = runfile.load(path)
    key = json.dumps(rf.for_sim())
    if key not in _SIMULATED:
        subprocess.run(
            [str(BIN / "dias-sim"), "--config", str(path), "--out", str(out), "--no-figure"],
            check=True,
            capture_output=True,
            env=ENV,
        )
        _SIMULATED[key] = json.loads((out / "result.json").read_text())
    return _SIMULATED[key]


def _same_search(got: dict, sim: dict) -> None:
    assert got["all_found"] and got["iterations"] == sim["iterations"]
    assert [s["found_at"] for s in got["sources"]] == [s["found_at"] for s in sim["sources"]]
    for a, b in zip(got["trajectories"], sim["trajectories"], strict=True):
        assert np.allclose(a, b, atol=1e-9, rtol=0)


def _launch(path: Path, *args: str, prefix: tuple[str, ...] = ()) -> subprocess.Popen:
    cmd = [*prefix, str(BIN / "dias-launch"), str(path), "--quiet", "--no-figure", *args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)


def _nothing_left(run: str) -> None:
    procs = subprocess.run(["pgrep", "-f", run], capture_output=True, text=True)
    assert procs.stdout.strip() == "", procs.stdout


@needs_netns
def test_one_router_bridges_two_networks_and_the_search_is_dias_sims(tmp_path: Path) -> None:
    run = f"hosts-{uuid.uuid4().hex[:6]}"
    with Hosts() as h:
        _two_networks(h)
        certs = _certs(tmp_path, "hub", ONE_ROUTER_BUNDLES)
        rf = _run_file(tmp_path, run, h, ONE_ROUTER, certs)
        proc = _launch(rf)
        _, err = proc.communicate(timeout=180)
        assert proc.returncode == 0, err
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    _same_search(result, _sim(rf, tmp_path / "sim"))
    logs = tmp_path / "out" / "logs"
    assert "routing run" in (logs / "router-hub.log").read_text()
    assert result["robots_lost"] == [] and result["robots_missing"] == []
    _nothing_left(run)


TWO_ROUTERS = (
    f"""
[[router]]
name = "east"
host = "gwe"
listen = ["tls/10.66.0.254:{PORT}", "tls/10.68.0.1:{PORT}"]
[[router]]
name = "west"
host = "gww"
listen = ["tls/10.67.0.254:{PORT}"]
connect = ["tls/10.68.0.1:{PORT}"]
[field]
host = "gwe"
mode = "client"
connect = ["tls/10.66.0.254:{PORT}"]
[recorder]
host = "gww"
mode = "client"
connect = ["tls/10.67.0.254:{PORT}"]
"""
    + ROBOTS
)


@needs_netns
def test_two_linked_routers_one_per_network(tmp_path: Path) -> None:
    """The field sits by one router and the recorder by the other: everything crosses the
    routers' own link."""
    run = f"hosts-{uuid.uuid4().hex[:6]}"
    with Hosts() as h:
        h.network("a", "10.66.0")
        h.network("b", "10.67.0")
        h.network("c", "10.68.0")
        h.host("gwe", a=254, c=1)
        h.host("gww", b=254, c=2)
        h.host("east", a=2)
        h.host("west", b=2)
        assert h.reaches("west", "10.67.0.254", PORT)
        assert not h.reaches("west", "10.66.0.254", PORT) and not h.reaches(
            "west", "10.68.0.1", PORT
        )
        assert not h.reaches("gww", "10.66.0.2", PORT)  # the routers do not forward IP
        bundles = {"gwe": "router-east,field", "gww": "router-west,supervisor",
                   "east": "robot-0,robot-1", "west": "robot-2"}  # fmt: skip
        certs = _certs(tmp_path, "east,west", bundles)
        rf = _run_file(tmp_path, run, h, TWO_ROUTERS, certs)
        proc = _launch(rf)
        _, err = proc.communicate(timeout=180)
        assert proc.returncode == 0, err
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    _same_search(result, _sim(rf, tmp_path / "sim"))
    _nothing_left(run)


@needs_netns
def test_each_host_launches_its_own_part_with_only_its_own_bundle(tmp_path: Path) -> None:
    """Three launchers, one per host, from one file; the full certificates folder is gone,
    so each host has nothing but its bundle."""
    run = f"hosts-{uuid.uuid4().hex[:6]}"
    with Hosts() as h:
        _two_networks(h)
        certs = tmp_path / "certs"
        rf = _run_file(tmp_path, run, None, ONE_ROUTER, certs)
        made = [str(BIN / "dias-certs"), "--config", str(rf), "--robots", "3"]
        subprocess.run(made, check=True, capture_output=True)  # one bundle per host of the file
        for f in certs.iterdir():
            if f.is_file():
                f.unlink()  # ca.key and every key: only the bundles are left
        for host, keys in ONE_ROUTER_BUNDLES.items():
            held = sorted(p.stem for p in (certs / "hosts" / host).glob("*.key"))
            assert held == sorted(keys.split(","))
        base = _launch(rf, "--host", "base", prefix=tuple(h.exec("base")))
        robots = [_launch(rf, "--host", x, prefix=tuple(h.exec(x))) for x in ("east", "west")]
        for p in robots:
            _, err = p.communicate(timeout=180)
            assert p.returncode == 0, err
        _, err = base.communicate(timeout=60)
        assert base.returncode == 0, err
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    _same_search(result, _sim(rf, tmp_path / "sim"))
    _nothing_left(run)


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="needs systemd-analyze")
def test_the_generated_units_pass_systemd_analyze_verify(tmp_path: Path) -> None:
    certs = _certs(tmp_path, "hub", ONE_ROUTER_BUNDLES)
    rf = _run_file(tmp_path, "units", None, ONE_ROUTER, certs)
    done = subprocess.run(
        [str(BIN / "dias-launch"), str(rf), "--systemd", str(tmp_path / "units")],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    units = sorted((tmp_path / "units").glob("*/*.service"))
    assert [u.parent.name for u in units].count("east") == 2 and len(units) == 6
    verify = ["systemd-analyze", "verify"]
    ok = subprocess.run([*verify, *map(str, units)], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    # the premise: verify does reject a broken unit
    bad = tmp_path / "bad.service"
    bad.write_text("[Service]\nExecStart=not-absolute --x\n")
    assert subprocess.run([*verify, str(bad)], capture_output=True).returncode != 0
    text = (tmp_path / "units" / "east" / "dias-units-agent-1.service").read_text()
    assert f"ExecStart={BIN}/dias-agent --id 1 --run units --config {rf}\n" in text


def test_another_hosts_bundle_does_not_make_a_robot(tmp_path: Path) -> None:
    """Robot 2 started with host east's bundle has no key of its own (exit 2); given east's
    key under its own name, its certificate says robot-0, and the access rules keep its
    robot-2 token from everyone: robots 0 and 1 wait for robot 2 in vain, where the same
    three with robot 2's own bundle (west's) form the swarm and run."""
    certs = _certs(tmp_path, "hub", ONE_ROUTER_BUNDLES)
    east, base = certs / "hosts" / "east", certs / "hosts" / "base"
    field, *eps = (f"tls/127.0.0.1:{p}" for p in free_ports(4))
    common = ["--run", "bundles", "--set", "paper3", "--trial", "0", "--connect", field]
    agent = [str(BIN / "dias-agent"), *common, "--start-timeout", "10", "--max-iters", "3"]
    own = subprocess.run([*agent, "--id", "2", "--certs", str(east), "--listen", eps[2]],
                         capture_output=True, text=True)  # fmt: skip
    assert own.returncode == 2 and "missing robot-2.key" in own.stderr
    assert len(own.stderr.strip().splitlines()) == 1
    fake = tmp_path / "fake"
    shutil.copytree(east, fake)
    (fake / "robot-0.pem").replace(fake / "robot-2.pem")  # the roster still names robot-2
    (fake / "robot-0.key").replace(fake / "robot-2.key")
    fieldsim = subprocess.Popen(
        [str(BIN / "dias-fieldsim"), "--run", "bundles", "--listen", field, "--certs", str(base),
         "--stay", "--quiet"], stderr=subprocess.PIPE, text=True)  # fmt: skip

    def swarm_with(robot_2_certs: Path) -> tuple[list[int], list[str]]:
        """Robots 0 and 1 (east's bundle) and robot 2 so certified: exit statuses, and what
        each said last."""
        bundles = (east, east, robot_2_certs)
        robots = [
            subprocess.Popen(
                [*agent, "--id", str(i), "--certs", str(c), "--listen", eps[i]],
                stderr=subprocess.PIPE,
                text=True,
            )
            for i, c in enumerate(bundles)
        ]
        errs = [p.communicate(timeout=90)[1] for p in robots]
        return [p.returncode for p in robots], [e.strip().splitlines()[-1] for e in errs]

    try:
        control = swarm_with(certs / "hosts" / "west")
        impostor = swarm_with(fake)
    finally:
        fieldsim.terminate()
        fieldsim.wait(10)
    assert control[0] == [0, 0, 0], control  # the premise: with its own bundle, robot 2 is in
    assert impostor[0] == [1, 1, 1]
    # robot 2's token reached neither robot.  (One of them also missed the other in some
    # runs: the impostor's session holds robot 0's certificate name, as robot 0's does.)
    for said in impostor[1][:2]:
        assert re.search(r"gave up waiting for robots? ([0-9]+, )*2 of run", said), impostor[1]
