"""Certificates of a run: one CA and one Ed25519 key and certificate per identity.

Every process of a secure run holds one identity, written in its certificate's
common name: ``robot-<i>``, ``field``, ``supervisor`` (the recorder and any
other observer) or ``router-<name>`` (a ``dias-router``, which forwards for
the others).  Zenoh's mutual TLS admits only peers whose certificate the run's
CA signed, and its access control (swarm.net.zsecurity) grants each common
name what that identity may do.  A certificates folder holds::

    ca.pem                 the CA certificate (public; every process needs it)
    ca.key                 the CA's private key (only to issue more; keep it off the robots)
    <identity>.pem         one certificate per identity (public)
    <identity>.key         its private key (only the process holding that identity needs it)

The folder's certificates are also the run's roster: the access rules are made
for exactly the identities that have a certificate there.  ``write_bundles``
cuts the folder into one bundle per host: the CA certificate and the whole
roster, and the keys of that host's identities only.
"""

from __future__ import annotations

import datetime
import ipaddress
import re
from collections.abc import Collection, Iterable, Mapping, Sequence
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric import ed25519
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from swarm.cliutil import write_new
from swarm.runschema import HOST_NAME, ROUTER_NAME

FIELD_IDENTITY = "field"
SUPERVISOR_IDENTITY = "supervisor"
CA_NAME = "ca"
ROUTER_PREFIX = "router-"
_IDENTITY = re.compile(
    rf"^(robot-(0|[1-9][0-9]{{0,3}})|field|supervisor|{ROUTER_PREFIX}{ROUTER_NAME.pattern})$"
)


class CertificateError(ValueError):
    """A certificates folder is missing, incomplete or unreadable (bad input)."""


def robot_identity(robot_id: int) -> str:
    return f"robot-{robot_id}"


def check_identity(name: str) -> str:
    if not _IDENTITY.match(name):
        raise CertificateError(
            f"identity {name!r:.80} must be robot-<i>, {FIELD_IDENTITY}, {SUPERVISOR_IDENTITY} "
            f"or {ROUTER_PREFIX}<name> (lower-case letters, digits and -)"
        )
    return name


def router_identity(name: str) -> str:
    return check_identity(f"{ROUTER_PREFIX}{name}")


def run_identities(n_robots: int) -> list[str]:
    """Everyone a run of ``n_robots`` needs: the robots, the field and the supervisor."""
    return [robot_identity(i) for i in range(n_robots)] + [FIELD_IDENTITY, SUPERVISOR_IDENTITY]


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


_HOSTNAME = re.compile(r"^[A-Za-z0-9]([A-Za-z0-9-]{0,62})(\.[A-Za-z0-9]([A-Za-z0-9-]{0,62}))*$")


def _san(hosts: Iterable[str]) -> x509.SubjectAlternativeName:
    """The certificate's addresses: IP addresses, or ASCII host names (CertificateError
    for anything else, e.g. an empty or non-ASCII name)."""
    names: list[x509.GeneralName] = []
    for h in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            if len(h) > 253 or not _HOSTNAME.match(h):
                raise CertificateError(
                    f"host {h!r:.80} is neither an IP address nor an ASCII host name"
                ) from None
            names.append(x509.DNSName(h))
    return x509.SubjectAlternativeName(names)


def _builder(
    subject: x509.Name, issuer: x509.Name, key: ed25519.Ed25519PrivateKey, days: float
) -> x509.CertificateBuilder:
    """A certificate of ``key`` for ``subject``, valid from 5 minutes ago (clock skew
    between machines) for ``days``."""
    now = datetime.datetime.now(datetime.timezone.utc)
    return (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(issuer)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
    )


def check_hosts(hosts: Sequence[str]) -> None:
    """CertificateError unless every host is an IP address or an ASCII host name."""
    _san(hosts)


def _write_key(path: Path, key: ed25519.Ed25519PrivateKey) -> None:
    data = key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )
    write_new(path, data, 0o600)


def _write_cert(path: Path, cert: x509.Certificate) -> None:
    write_new(path, cert.public_bytes(serialization.Encoding.PEM))


def make_ca(folder: Path, days: float = 7.0) -> None:
    """A fresh CA in ``folder`` (ca.pem, ca.key)."""
    folder.mkdir(parents=True, exist_ok=True)
    key = ed25519.Ed25519PrivateKey.generate()
    cert = (
        _builder(_name("dias-ca"), _name("dias-ca"), key, days)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                key_cert_sign=True,
                crl_sign=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .sign(key, None)
    )
    _write_key(folder / f"{CA_NAME}.key", key)
    _write_cert(folder / f"{CA_NAME}.pem", cert)


def issue(
    folder: Path, identity: str, hosts: Sequence[str] = ("127.0.0.1", "localhost"), days: float = 7
) -> None:
    """``identity``'s key and certificate, signed by the CA in ``folder``."""
    check_identity(identity)
    try:
        ca_key = serialization.load_pem_private_key((folder / f"{CA_NAME}.key").read_bytes(), None)
        ca_cert = x509.load_pem_x509_certificate((folder / f"{CA_NAME}.pem").read_bytes())
    except (OSError, ValueError) as e:
        raise CertificateError(f"{folder}: no usable CA ({e})") from None
    if not isinstance(ca_key, ed25519.Ed25519PrivateKey):
        raise CertificateError(f"{folder}/{CA_NAME}.key is not an Ed25519 key")
    key = ed25519.Ed25519PrivateKey.generate()
    cert = (
        _builder(_name(identity), ca_cert.subject, key, days)
        .add_extension(_san(hosts), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.ExtendedKeyUsage(
                [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
            ),
            critical=False,
        )
        .sign(ca_key, None)
    )
    _write_key(folder / f"{identity}.key", key)
    _write_cert(folder / f"{identity}.pem", cert)


def make_run(
    folder: Path,
    n_robots: int,
    hosts: Sequence[str] = ("127.0.0.1", "localhost"),
    days: float = 7.0,
    routers: Sequence[str] = (),
) -> list[str]:
    """A fresh CA and a certificate for every identity of a run, and for a router-<name> per
    one of ``routers``; returns the identities."""
    names = run_identities(n_robots) + [router_identity(r) for r in dict.fromkeys(routers)]
    make_ca(folder, days)
    for name in names:
        issue(folder, name, hosts, days)
    return names


def roster(folder: Path) -> list[str]:
    """The identities with a certificate in ``folder`` (the CA aside), sorted."""
    if not (folder / f"{CA_NAME}.pem").is_file():
        raise CertificateError(f"{folder}: no {CA_NAME}.pem (make one with dias-certs)")
    names = sorted(p.stem for p in folder.glob("*.pem") if p.stem != CA_NAME)
    for name in names:
        check_identity(name)
    return names


def own_files(folder: Path, identity: str) -> tuple[Path, Path, Path]:
    """(CA certificate, our certificate, our key) for ``identity``; CertificateError names
    what is missing."""
    check_identity(identity)
    paths = (folder / f"{CA_NAME}.pem", folder / f"{identity}.pem", folder / f"{identity}.key")
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        raise CertificateError(f"{folder}: missing {', '.join(missing)} for identity {identity}")
    return paths


def validity(cert: Path) -> tuple[datetime.datetime, datetime.datetime]:
    """(not valid before, not valid after) of the certificate at ``cert``, in UTC."""
    try:
        c = x509.load_pem_x509_certificate(cert.read_bytes())
    except (OSError, ValueError) as e:
        raise CertificateError(f"{cert}: no readable certificate ({e})") from None
    return c.not_valid_before_utc, c.not_valid_after_utc


def check_bundles(
    hosts: Mapping[str, Sequence[str]], identities: Collection[str], out: Path
) -> None:
    """CertificateError unless every host is a safe folder name, new in ``out``, and holds one
    or more of ``identities`` (those with a certificate and key), none given to two hosts (its
    key would be on both, and either could act as it)."""
    owner: dict[str, str] = {}
    folders: dict[str, str] = {}
    for host, names in hosts.items():
        if not HOST_NAME.fullmatch(host):
            raise CertificateError(
                f"host {host!r:.80} must be 1-64 letters, digits, _ . or -, not starting with . "
                "or -"
            )
        if host.casefold() in folders:  # one folder on a case-insensitive file system
            raise CertificateError(
                f"hosts {folders[host.casefold()]} and {host} differ only in case"
            )
        folders[host.casefold()] = host
        if (out / host).exists() or (out / host).is_symlink():
            raise CertificateError(f"{out / host} already exists (remove it, or bundle elsewhere)")
        if not names:
            raise CertificateError(f"host {host} has no identity")
        for name in names:
            check_identity(name)
            if name not in identities:
                raise CertificateError(f"{name} (for host {host}) has no certificate and key")
            if name in owner:
                raise CertificateError(f"{name} is given twice ({owner[name]} and {host})")
            owner[name] = host


def keyed(folder: Path) -> list[str]:
    """The identities of ``folder``'s roster whose key is there too: those a bundle can hold."""
    return [name for name in roster(folder) if (folder / f"{name}.key").is_file()]


def write_bundles(folder: Path, out: Path, hosts: Mapping[str, Sequence[str]]) -> list[Path]:
    """One folder ``out/<host>`` per host, to copy to that host as its ``--certs``: ca.pem and
    every identity's certificate (the roster, from which each process makes everyone's access
    rules), and the keys of only that host's identities (never ca.key).  Everything is
    checked before anything is written; returns the folders."""
    names = roster(folder)
    check_bundles(hosts, keyed(folder), out)
    made: list[Path] = []
    for host, ids in hosts.items():
        bundle = out / host
        bundle.mkdir(mode=0o700, parents=True)  # fails on anything already there
        for name in [CA_NAME, *names]:
            write_new(bundle / f"{name}.pem", (folder / f"{name}.pem").read_bytes())
        for name in ids:
            write_new(bundle / f"{name}.key", (folder / f"{name}.key").read_bytes(), 0o600)
        made.append(bundle)
    return made
