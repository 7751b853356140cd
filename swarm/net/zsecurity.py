"""Mutual TLS and access control for every Zenoh session of a secure run.

Authentication is Zenoh's mutual TLS: a peer without a certificate from the
run's CA cannot connect at all.  Authorisation is Zenoh's access control,
keyed on the certificate's common name (swarm.net.pki).  Every process loads the
same rules, because in peer mode each process filters what reaches it
(ingress) and what it sends (egress); there is no router to trust.

What each identity may send to a peer (ingress rules, for integrity):

================  ===========================================================
robot-<i>         puts under ``robot/<i>/**`` only, the token ``alive/<i>``,
                  subscriptions to robot data, queries on ``field/*/<i>``
field             puts and queryables under ``field/**``, their replies,
                  the token ``alive/field``
supervisor        subscriptions to everything, the query ``field/info``;
                  it publishes nothing
router-<name>     anything under the run's prefix: a router forwards what
                  the others send, and applies these same rules to each of
                  them where they connect to it (trusted, as the CA is)
================  ===========================================================

What a peer may be sent (egress rules, for confidentiality): robots receive
robot data, tokens and the field's replies to their own queries; only the
supervisor receives the scenario (``field/run``) and the field's status
(``field/info``).  Everything is under ``dias/<run>/``, so the rules of one
run grant nothing in another.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from swarm.net import pki
from swarm.wire import keys

LIVELINESS_WATCH = ("declare_liveliness_subscriber", "liveliness_query")


def _robot_rules(p: str, i: int) -> tuple[list, list]:
    ingress = [
        (["put"], [f"{p}/robot/{i}/**"]),
        (["liveliness_token"], [f"{p}/alive/{i}", f"{p}/alive/{i}/short"]),
        (["declare_subscriber"], [f"{p}/robot/**"]),
        (list(LIVELINESS_WATCH), [f"{p}/alive/**"]),
        (["query"], [f"{p}/field/{kind}/{i}" for kind in keys.FIELD_REQUESTS]),
    ]
    egress = [
        (["put"], [f"{p}/robot/**"]),
        (["liveliness_token", *LIVELINESS_WATCH], [f"{p}/alive/**"]),
        (["declare_subscriber"], [f"{p}/**"]),
        (["declare_queryable"], [f"{p}/field/{kind}/*" for kind in keys.FIELD_REQUESTS]),
        (["reply"], [f"{p}/field/{kind}/{i}" for kind in keys.FIELD_REQUESTS]),
    ]
    return ingress, egress


def _field_rules(p: str) -> tuple[list, list]:
    ingress = [
        (["put", "declare_queryable", "reply"], [f"{p}/field/**"]),
        (["liveliness_token"], [f"{p}/alive/field"]),
        (list(LIVELINESS_WATCH), [f"{p}/alive/**"]),
    ]
    egress = [
        (["query"], [f"{p}/field/**"]),
        (["declare_subscriber"], [f"{p}/**"]),
        (["liveliness_token", *LIVELINESS_WATCH], [f"{p}/alive/**"]),
    ]
    return ingress, egress


def _supervisor_rules(p: str) -> tuple[list, list]:
    ingress = [
        (["declare_subscriber"], [f"{p}/**"]),
        (list(LIVELINESS_WATCH), [f"{p}/alive/**"]),
        (["query"], [f"{p}/field/info"]),
    ]
    egress = [
        (["put", "reply", "declare_queryable"], [f"{p}/**"]),
        (["liveliness_token", *LIVELINESS_WATCH], [f"{p}/alive/**"]),
    ]
    return ingress, egress


ALL_MESSAGES = [
    "put",
    "delete",
    "declare_subscriber",
    "declare_queryable",
    "query",
    "reply",
    "liveliness_token",
    *LIVELINESS_WATCH,
]


def _router_rules(p: str) -> tuple[list, list]:
    """Everything of the run both ways: what a router passes on was checked, as its
    sender's, where the sender connected (every router loads these rules too)."""
    grant = [(ALL_MESSAGES, [f"{p}/**"])]
    return grant, list(grant)


def _rules_of(p: str, identity: str) -> tuple[list, list]:
    if identity.startswith(pki.ROUTER_PREFIX):
        return _router_rules(p)
    if identity == pki.FIELD_IDENTITY:
        return _field_rules(p)
    if identity == pki.SUPERVISOR_IDENTITY:
        return _supervisor_rules(p)
    return _robot_rules(p, int(identity.removeprefix("robot-")))


def access_control(run: str, identities: Iterable[str]) -> dict[str, Any]:
    """Zenoh's ``access_control`` section for ``run``: deny by default, then each identity's
    ingress and egress rules, bound to its certificate common name."""
    p = keys.prefix(run)
    rules: list[dict] = []
    subjects: list[dict] = []
    policies: list[dict] = []
    for name in identities:
        pki.check_identity(name)
        ids: list[str] = []
        for flow, grants in zip(("ingress", "egress"), _rules_of(p, name), strict=True):
            for n, (messages, key_exprs) in enumerate(grants):
                rule_id = f"{name}-{flow}-{n}"
                rules.append(
                    {
                        "id": rule_id,
                        "messages": messages,
                        "flows": [flow],
                        "permission": "allow",
                        "key_exprs": key_exprs,
                    }
                )
                ids.append(rule_id)
        subjects.append({"id": name, "cert_common_names": [name]})
        policies.append({"id": name, "rules": ids, "subjects": [name]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def tls_link(certs: Path, identity: str) -> dict[str, Any]:
    """Zenoh's ``transport/link/tls`` section: our certificate both ways, the CA's to check
    theirs, and a client certificate required.  Identity is the common name, not the
    address, so host names are not checked (no need to put every robot's IP in its cert)."""
    ca, cert, key = (str(p) for p in pki.own_files(certs, identity))
    return {
        "root_ca_certificate": ca,
        "enable_mtls": True,
        "listen_private_key": key,
        "listen_certificate": cert,
        "connect_private_key": key,
        "connect_certificate": cert,
        "verify_name_on_connect": False,
    }


def check_tls_endpoints(endpoints: Sequence[str]) -> None:
    """With certificates, every endpoint is a TLS one (a tcp/ endpoint would carry no
    identity, so the access rules would refuse everything on it)."""
    plain = [e for e in endpoints if not e.startswith("tls/")]
    if plain:
        raise pki.CertificateError(
            f"with --certs every endpoint must be tls/HOST:PORT, not {', '.join(plain)}"
        )


def ros_rules(identity: str, domain: int, namespace: str) -> list[dict[str, Any]]:
    """What a robot's ROS 2 sessions (its body's and its ROS robot's, both holding
    ``identity``) may exchange: only that robot's topics in ROS domain ``domain``, under
    ``namespace`` and ``/dias<namespace>`` (its pictures), and the graph tokens of nodes
    in that namespace.  The names are ROS's own: ROS nodes know nothing of runs."""
    pki.check_identity(identity)
    ns = namespace.strip("/")
    mangled = "%" + ns.replace("/", "%")
    grants = [
        (["put", "declare_subscriber"], [f"{domain}/{ns}/**", f"{domain}/dias/{ns}/**"]),
        (["liveliness_token"], [f"@ros2_lv/{domain}/*/*/*/*/*/{mangled}/**"]),
        (list(LIVELINESS_WATCH), [f"@ros2_lv/{domain}/**"]),
    ]
    return [
        {
            "id": f"{identity}-ros-{flow}-{n}",
            "messages": messages,
            "flows": [flow],
            "permission": "allow",
            "key_exprs": key_exprs,
        }
        for flow in ("ingress", "egress")
        for n, (messages, key_exprs) in enumerate(grants)
    ]


def secure_sections(
    certs: Path, identity: str, run: str, ros: tuple[int, str] | None = None
) -> dict[str, str]:
    """Config path -> JSON value, to insert into a Zenoh config: the run's rules, and with
    ``ros`` (domain, namespace) those of ``identity``'s ROS 2 topics too."""
    link = tls_link(certs, identity)  # first: it names a missing certificate or key
    rules = access_control(run, pki.roster(certs))
    if ros is not None:
        extra = ros_rules(identity, *ros)
        rules["rules"] += extra
        policy = next(p for p in rules["policies"] if p["id"] == identity)
        policy["rules"] += [r["id"] for r in extra]
    return {
        "transport/link/tls": json.dumps(link),
        "access_control": json.dumps(rules),
    }
