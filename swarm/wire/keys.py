"""Zenoh key expressions of a run, all under ``dias/<run>/``.

==========================================  ====================================
key                                         what
==========================================  ====================================
``dias/<run>/robot/<id>/state``             position and mode, every iteration
``dias/<run>/robot/<id>/consensus/<to>``    gossip value for ``<to>``, every iteration
                                            and round
``dias/<run>/robot/<id>/samples``           samples handed to peers, each labelled
                                            with the robot it is for
``dias/<run>/robot/<id>/sources``           the sources robot ``<id>`` knows of
``dias/<run>/robot/<id>/estimate``          GP mean in its cell, mode (observers)
``dias/<run>/robot/<id>/run``               start and finish of robot ``<id>``
``dias/<run>/robot/<id>/join``              robot ``<id>``, restarted, takes part again
                                            from the message's iteration
``dias/<run>/robot/<id>/clock``             robot ``<id>`` has done its event of a tick
                                            (replaying an async run's schedule)
``dias/<run>/field/run``                    the scenario, published by the field
``dias/<run>/field/<request>/<id>``         robot ``<id>``'s measure, detect, status,
                                            confirm or locate query to the field
``dias/<run>/field/info``                   the field's status for the supervisor, JSON
``dias/<run>/alive/<id>``                   liveliness token of robot ``<id>``
``dias/<run>/alive/field``                  liveliness token of the field
==========================================  ====================================

``<run>`` keeps swarms that share a network apart.  Every payload is a
msgpack map with a schema version (``swarm.wire.codec``), and a receiver believes
it only if the key names the same sender, kind and recipient as the payload
(:func:`check_topic`); in a secure run the access rules let only robot
``<id>`` publish under ``robot/<id>/`` (swarm.net.zsecurity).
"""

from __future__ import annotations

import re

from swarm.wire.messages import (
    ADDRESSED_KINDS,
    ESTIMATE,
    FIELD,
    PEER_KINDS,
    REQUEST_KINDS,
    RUN,
    Message,
)

ROOT = "dias"
FIELD_REQUESTS = tuple(sorted(REQUEST_KINDS))
_RUN_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def check_run_name(run: str) -> str:
    """A run name is one key chunk and one safe path component (outputs are named after
    it): letters, digits, ``_ . -``, starting with a letter or digit, so never ``.``,
    ``..``, a hidden name or one that reads as an option; no ``/``, ``*``, ``$``."""
    if not _RUN_NAME.match(run):
        raise ValueError(
            f"run name {run!r} must be 1-64 characters of letters, digits, '_', '.' or '-', "
            "starting with a letter or digit"
        )
    return run


def prefix(run: str) -> str:
    return f"{ROOT}/{check_run_name(run)}"


def topic(run: str, msg: Message) -> str:
    """Where a published message goes."""
    if msg.sender == FIELD:
        return f"{prefix(run)}/field/{msg.kind}"
    key = f"{prefix(run)}/robot/{msg.sender}/{msg.kind}"
    return f"{key}/{msg.to}" if msg.kind in ADDRESSED_KINDS else key


def subscription(run: str, kind: str, me: int | None = None) -> str:
    """What a robot subscribes to for one kind (addressed kinds: only what is for ``me``)."""
    key = f"{prefix(run)}/robot/*/{kind}"
    return f"{key}/{me}" if kind in ADDRESSED_KINDS else key


def field_query(run: str, kind: str, robot_id: int | str = "*") -> str:
    """Where robot ``robot_id`` sends a request (``"*"``: where the field answers them all).
    The id in the key is what the access rules check, so the field knows who asks."""
    return f"{prefix(run)}/field/{kind}/{robot_id}"


def kind_of(run: str, key: str) -> str:
    """The message kind a published key names ("" if it is not one of ``run``'s)."""
    parts = key.split("/")
    head = prefix(run).split("/")
    if parts[: len(head)] != head:
        return ""
    rest = parts[len(head) :]
    if len(rest) >= 3 and rest[0] == "robot":
        return rest[2]
    return rest[1] if len(rest) == 2 and rest[0] == "field" else ""


def sender_of(run: str, key: str, n_robots: int) -> int | None:
    """The robot a published key of ``run`` names (None if none of ``0..n_robots-1``): who
    sent it, as far as the access rules are concerned."""
    head = f"{prefix(run)}/robot/"
    tail = key[len(head) :].split("/", 1)[0] if key.startswith(head) else ""
    return int(tail) if tail.isdigit() and len(tail) <= 6 and int(tail) < n_robots else None


ROBOT_TOPICS = frozenset({*PEER_KINDS, ESTIMATE, RUN})
"""The kinds a robot publishes (the last chunk of ``robot/<id>/<kind>``)."""


def _canonical_id(chunk: str) -> bool:
    return chunk.isdigit() and len(chunk) <= 6 and chunk == str(int(chunk))


def is_topic(run: str, key: str) -> bool:
    """Whether ``key`` has the shape of a message topic of ``run``: ``field/run``, or
    ``robot/<id>/<kind>`` with a recipient ``/<to>`` exactly for the addressed kinds (ids
    written as plain numbers), so that an observer keeps no channel for any other key."""
    head = f"{prefix(run)}/"
    parts = key[len(head) :].split("/") if key.startswith(head) else []
    if parts == ["field", RUN]:
        return True
    if len(parts) not in (3, 4) or parts[0] != "robot" or not _canonical_id(parts[1]):
        return False
    if parts[2] not in ROBOT_TOPICS or (len(parts) == 4) != (parts[2] in ADDRESSED_KINDS):
        return False
    return len(parts) == 3 or _canonical_id(parts[3])


def check_topic(run: str, key: str, msg: Message) -> bool:
    """Whether ``key`` is exactly where ``msg``'s sender publishes it in ``run``."""
    return key == topic(run, msg)


def query_sender(run: str, kind: str, key: str) -> int | None:
    """The robot id a request key names, None if it is not a request key of ``kind``."""
    head = f"{prefix(run)}/field/{kind}/"
    tail = key[len(head) :] if key.startswith(head) else ""
    return int(tail) if tail.isdigit() and len(tail) <= 6 else None


def alive(run: str, who: int | str) -> str:
    """Liveliness token of a robot id, or of ``"field"``."""
    return f"{prefix(run)}/alive/{who}"


def short_start(run: str, who: int) -> str:
    """Liveliness token of a robot that went on without some of the swarm (--min-robots):
    a robot that comes later sees it and joins as a restarted one does."""
    return f"{alive(run, who)}/short"


def everything(run: str) -> str:
    return f"{prefix(run)}/**"


def parse_alive(key: str) -> int | str | None:
    """The robot id (or "field") a liveliness key names, None if it is not one."""
    tail = key.rsplit("/", 1)[-1]
    if tail == "field":
        return tail
    return int(tail) if tail.isdigit() else None
