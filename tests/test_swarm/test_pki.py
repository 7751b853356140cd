"""dias-certs and the secure Zenoh config: certificates a TLS peer accepts, bad input exit 2."""

from __future__ import annotations

import stat
import subprocess
import sys
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.x509.oid import NameOID

from swarm.net import pki
from swarm.net.certs_cli import main as certs_main
from swarm.net.zsession import ZenohSetupError, make_config

BIN = Path(sys.executable).parent


def test_a_run_gets_one_ca_signed_certificate_per_identity(tmp_path: Path) -> None:
    assert certs_main([str(tmp_path / "c"), "--robots", "2"]) == 0
    folder = tmp_path / "c"
    assert pki.roster(folder) == ["field", "robot-0", "robot-1", "supervisor"]
    ca = x509.load_pem_x509_certificate((folder / "ca.pem").read_bytes())
    for name in pki.roster(folder):
        cert = x509.load_pem_x509_certificate((folder / f"{name}.pem").read_bytes())
        cn = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value
        assert cn == name
        ca.public_key().verify(cert.signature, cert.tbs_certificate_bytes)  # raises if not
        assert stat.S_IMODE((folder / f"{name}.key").stat().st_mode) == 0o600
    assert certs_main([str(folder), "--issue", "robot-2"]) == 0
    assert "robot-2" in pki.roster(folder)


def test_a_key_is_written_as_a_new_0600_file_never_through_a_planted_link(tmp_path) -> None:
    folder = tmp_path / "c"
    assert certs_main([str(folder), "--robots", "2"]) == 0
    victim = tmp_path / "victim"
    victim.write_text("the attacker reads this file\n")
    victim.chmod(0o644)
    (folder / "robot-1.key").unlink()
    (folder / "robot-1.key").symlink_to(victim)  # the premise: a planted link
    (folder / "robot-1.pem").unlink()
    (folder / "robot-1.pem").symlink_to(victim)
    assert (folder / "robot-1.key").is_symlink()
    loose = folder / "robot-0.key"
    loose.chmod(0o644)  # an older file's looser mode must not survive a re-issue
    assert certs_main([str(folder), "--issue", "robot-1"]) == 0
    assert certs_main([str(folder), "--issue", "robot-0"]) == 0
    assert victim.read_text() == "the attacker reads this file\n"  # not written through
    for name in ("robot-0", "robot-1"):
        key = folder / f"{name}.key"
        assert not key.is_symlink() and stat.S_IMODE(key.stat().st_mode) == 0o600
        assert b"PRIVATE KEY" in key.read_bytes()
        assert not (folder / f"{name}.pem").is_symlink()
    assert not list(folder.glob(".*.new"))  # no temporary file left


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--robots", "0"], "--robots must be in 1..1000"),
        (["--robots", "2", "--days", "nan"], "--days"),
        (["--issue", "robot-x"], "must be robot-<i>"),
        (["--issue", "robot-1"], "no usable CA"),
        (["--robots", "1", "--host", "ä.."], "neither an IP address nor an ASCII host name"),
        (["--robots", "1", "--host", ""], "neither an IP address"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys, argv, says) -> None:
    assert certs_main([str(tmp_path / "c"), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dias-certs: error: ") and says in err and err.count("\n") == 1
    assert not (tmp_path / "c" / "ca.pem").exists()  # checked before anything is written


def test_certs_need_tls_endpoints_and_a_complete_folder(tmp_path: Path) -> None:
    pki.make_run(tmp_path, 1)
    with pytest.raises(ZenohSetupError, match="must be tls/"):
        make_config(["tcp/127.0.0.1:7447"], certs=tmp_path, identity="robot-0", run="r")
    (tmp_path / "robot-0.key").unlink()
    with pytest.raises(ZenohSetupError, match=r"missing robot-0\.key"):
        make_config(["tls/127.0.0.1:7447"], certs=tmp_path, identity="robot-0", run="r")


@pytest.mark.processes
def test_an_agent_with_a_missing_certificates_folder_says_so_in_one_line(tmp_path) -> None:
    proc = subprocess.run(
        [str(BIN / "dias-agent"), "--id", "0", "--run", "r", "--certs", str(tmp_path / "no")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stderr
    assert "no ca.pem" in proc.stderr or "missing" in proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
