"""dias-certs --bundle: one folder per host with every certificate and only that host's keys;
the validity it states; bad input exit 2 with nothing written; a roster without an
identity's certificate denies it."""

from __future__ import annotations

import datetime
import os
import re
import shutil
import stat
import time
from pathlib import Path

import pytest
import zenoh
from cryptography import x509
from cryptography.hazmat.primitives import serialization

from swarm.net import pki
from swarm.net.certs_cli import main as certs_main
from swarm.net.zsession import make_config
from swarm.ports import free_port

HOSTS = {"base": ["field", "supervisor", "router-a"], "bot0": ["robot-0"], "bot1": ["robot-1"]}
BUNDLES = [f"--bundle={host}={','.join(ids)}" for host, ids in HOSTS.items()]


def _end(cert: Path) -> str:
    after = x509.load_pem_x509_certificate(cert.read_bytes()).not_valid_after_utc
    return f"{after:%Y-%m-%d %H:%M} UTC"


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_each_bundle_holds_every_certificate_and_only_its_hosts_keys(tmp_path: Path) -> None:
    certs = tmp_path / "c"
    assert certs_main([str(certs), "--robots", "2", "--routers", "a", *BUNDLES]) == 0
    run = pki.roster(certs)
    assert run == ["field", "robot-0", "robot-1", "router-a", "supervisor"]
    assert sorted(p.name for p in (certs / "hosts").iterdir()) == sorted(HOSTS)
    assert not list((certs / "hosts").rglob("ca.key"))
    for host, ids in HOSTS.items():
        bundle = certs / "hosts" / host
        assert stat.S_IMODE(os.stat(bundle).st_mode) == 0o700
        names = {p.name for p in bundle.iterdir()}
        assert names == {"ca.pem", *(f"{n}.pem" for n in run), *(f"{n}.key" for n in ids)}
        assert pki.roster(bundle) == run
        for name in names:
            assert (bundle / name).read_bytes() == (certs / name).read_bytes()
            st = os.stat(bundle / name, follow_symlinks=False)
            assert stat.S_ISREG(st.st_mode)
            mode = stat.S_IMODE(st.st_mode)
            assert mode == 0o600 if name.endswith(".key") else not mode & 0o022
        for name in ids:  # each bundle is a complete --certs for its identities
            make_config(["tls/127.0.0.1:7447"], certs=bundle, identity=name, run="r")


def test_the_stated_validity_is_the_certificates_end(tmp_path: Path, capsys) -> None:
    certs = tmp_path / "c"
    assert certs_main([str(certs), "--robots", "1", "--bundle", "bot0=robot-0"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "wrote bundles for bot0 to" in out
    ends = {_end(p) for p in certs.glob("*.pem")}
    stated = re.search(r"valid until (.+ UTC) \((.+)\)$", out.strip())
    assert stated is not None and stated.group(2) == "7 days"
    assert stated.group(1) == min(ends)  # the CA's, made a moment before the others

    assert certs_main([str(tmp_path / "d"), "--robots", "1", "--days", "0.5"]) == 0
    out = capsys.readouterr().out
    assert out.strip().endswith(f"valid until {_end(tmp_path / 'd' / 'robot-0.pem')} (12 hours)")

    # a certificate asked for longer than its CA has left ends with the CA, and says so
    assert certs_main([str(certs), "--issue", "robot-1", "--days", "30"]) == 0
    out = capsys.readouterr().out
    assert _end(certs / "robot-1.pem") > _end(certs / "ca.pem")
    assert out.strip().endswith(f"valid until {_end(certs / 'ca.pem')} (7 days, the CA's end)")


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--bundle", "bot0"], "expected HOST=ID[,ID...]"),
        (["--bundle", "bot0="], "expected HOST=ID[,ID...]"),
        (["--bundle", "bot0=robot-x"], "must be robot-<i>"),
        (["--bundle", "bot0=robot-0,"], "identity '' must be"),
        (["--bundle", "bot0=robot-5"], "robot-5 (for host bot0) has no certificate"),
        (["--bundle", "bot0=router-a"], "router-a (for host bot0) has no certificate"),
        (["--bundle", "a=robot-0", "--bundle", "b=robot-1,robot-0"], "robot-0 is given twice"),
        (["--bundle", "a=robot-0", "--bundle", "a=robot-1"], "host a given twice"),
        (["--bundle", "a=robot-0", "--bundle", "A=robot-1"], "differ only in case"),
        (["--bundle", "../x=robot-0"], "must be 1-64 letters"),
        (["--bundle", ".x=robot-0"], "must be 1-64 letters"),
        (["--bundle=-x=robot-0"], "must be 1-64 letters"),
        (["--bundle", f"{'h' * 65}=robot-0"], "must be 1-64 letters"),
        (["--routers", "A"], "identity 'router-A' must be"),
    ],
)
def test_bad_bundles_of_a_new_run_are_one_line_exit_2_and_write_nothing(
    tmp_path: Path, capsys, argv, says
) -> None:
    assert certs_main([str(tmp_path / "c"), "--robots", "2", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dias-certs: error: ") and says in err and err.count("\n") == 1
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize(
    "argv, says",
    [
        ([], "give --robots N, --issue NAME or --bundle HOST=ID"),
        (["--issue", "robot-2", "--routers", "a"], "--routers goes with --robots"),
        (["--bundle", "a=robot-9"], "robot-9 (for host a) has no certificate"),
        (["--bundle", "a=robot-1"], "robot-1 (for host a) has no certificate and key"),
        (["--issue", "robot-2", "--bundle", "a=robot-2,robot-0", "--bundle", "b=robot-2"], "twice"),
        (["--bundle", "old=robot-0"], "already exists"),
        (["--bundle", "planted=robot-0"], "already exists"),
    ],
)
def test_bad_bundles_of_a_made_run_are_one_line_exit_2_and_write_nothing(
    tmp_path: Path, capsys, argv, says
) -> None:
    certs = tmp_path / "c"
    pki.make_run(certs, 2)
    (certs / "robot-1.key").unlink()  # the robot's own host keeps it; a bundle cannot
    (certs / "hosts" / "old").mkdir(parents=True)
    victim = tmp_path / "victim"
    victim.mkdir()
    (certs / "hosts" / "planted").symlink_to(victim)
    before = _files(certs)
    assert certs_main([str(certs), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dias-certs: error: ") and says in err and err.count("\n") == 1
    assert _files(certs) == before and not list(victim.iterdir())


def test_bundling_a_made_run_again_after_an_identity_left(tmp_path: Path, capsys) -> None:
    certs = tmp_path / "c"
    assert certs_main([str(certs), "--robots", "3"]) == 0
    for suffix in (".pem", ".key"):
        (certs / f"robot-2{suffix}").unlink()
    assert certs_main([str(certs), "--bundle", "bot0=robot-0", "--bundle", "bot1=robot-1"]) == 0
    assert "wrote bundles for bot0, bot1" in capsys.readouterr().out
    assert pki.roster(certs / "hosts" / "bot0") == ["field", "robot-0", "robot-1", "supervisor"]


def test_bundling_an_expired_certificate_says_so(tmp_path: Path, capsys) -> None:
    certs = tmp_path / "c"
    pki.make_run(certs, 1)
    old = x509.load_pem_x509_certificate((certs / "robot-0.pem").read_bytes())
    now = datetime.datetime.now(datetime.timezone.utc)
    ca_key = serialization.load_pem_private_key((certs / "ca.key").read_bytes(), None)
    expired = (
        x509.CertificateBuilder()
        .subject_name(old.subject)
        .issuer_name(old.issuer)
        .public_key(old.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(days=10))
        .not_valid_after(now - datetime.timedelta(days=3))
        .sign(ca_key, None)
    )
    (certs / "robot-0.pem").write_bytes(expired.public_bytes(serialization.Encoding.PEM))
    assert certs_main([str(certs), "--bundle", "bot0=robot-0"]) == 0
    out = capsys.readouterr().out
    assert out.strip().endswith(f"; expired {_end(certs / 'robot-0.pem')}")


def _put_heard(sender: Path, receiver: Path) -> tuple[list[str], int]:
    """robot-1 (bundle ``sender``) puts and holds its token, robot-0 (bundle ``receiver``)
    listens: (the keys robot-0 heard robot-1 put, the peers robot-0 had)."""
    port = free_port()
    rx = zenoh.open(
        make_config([f"tls/127.0.0.1:{port}"], certs=receiver, identity="robot-0", run="r")
    )
    tx = zenoh.open(
        make_config([], [f"tls/127.0.0.1:{port}"], certs=sender, identity="robot-1", run="r")
    )
    try:
        heard: list[str] = []
        rx.declare_subscriber("dias/r/robot/1/**", lambda s: heard.append(str(s.key_expr)))
        rx.liveliness().declare_subscriber("dias/r/alive/1", lambda s: heard.append("token"))
        deadline = time.monotonic() + 10
        while not list(rx.info.peers_zid()) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)  # the subscriptions reach the other side
        token = tx.liveliness().declare_token("dias/r/alive/1")
        for _ in range(5):
            tx.put("dias/r/robot/1/state", b"x")
            time.sleep(0.1)
        time.sleep(1.0)
        token.undeclare()
        return heard, len(list(rx.info.peers_zid()))
    finally:
        tx.close()
        rx.close()


@pytest.mark.processes
def test_a_roster_without_an_identitys_certificate_denies_it(tmp_path: Path) -> None:
    certs = tmp_path / "c"
    assert (
        certs_main([str(certs), "--robots", "2", "--bundle=b0=robot-0", "--bundle=b1=robot-1"]) == 0
    )
    b0, b1 = certs / "hosts" / "b0", certs / "hosts" / "b1"
    heard, peers = _put_heard(b1, b0)
    assert peers == 1 and "token" in heard and "dias/r/robot/1/state" in heard
    revoked = tmp_path / "b0-revoked"
    shutil.copytree(b0, revoked)
    (revoked / "robot-1.pem").unlink()  # robot-1's certificate still verifies under ca.pem
    heard, peers = _put_heard(b1, revoked)
    assert peers == 1 and heard == []  # the link opens; the access rules deny everything
