"""Zenoh key expressions of a run, all under ``dias/<run>/``.

==========================================  ====================================
key                                         what
==========================================  ====================================
``dias/<run>/robot/<id>/state``             position and mode, every iteration
``dias/<run>/robot/<id>/consensus``         gossip value, every iteration and round
``dias/<run>/robot/<id>/samples/<to>``      samples handed to robot ``<to>``
``dias/<run>/robot/<id>/sources``           the sources robot ``<id>`` knows of
``dias/<run>/robot/<id>/estimate``          GP mean in its cell, mode (observers)
``dias/<run>/robot/<id>/run``               start and finish of robot ``<id>``
``dias/<run>/field/run``                    the scenario, published by the field
``dias/<run>/field/measure|detect|status``  the field's queryables
``dias/<run>/field/info``                   the field's public status, JSON
``dias/<run>/alive/<id>``                   liveliness token of robot ``<id>``
``dias/<run>/alive/field``                  liveliness token of the field
==========================================  ====================================

``<run>`` keeps swarms that share a network apart.  Every payload is a
msgpack map with a schema version (``swarm.codec``).
"""

from __future__ import annotations

import re

from swarm.messages import ADDRESSED_KINDS, FIELD, Message

ROOT = "dias"
_RUN_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


def check_run_name(run: str) -> str:
    """A run name is one key chunk: letters, digits, ``_ . -``; no ``/``, ``*``, ``$``."""
    if not _RUN_NAME.match(run):
        raise ValueError(
            f"run name {run!r} must be 1-64 characters of letters, digits, '_', '.' or '-'"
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


def field_query(run: str, kind: str) -> str:
    return f"{prefix(run)}/field/{kind}"


def alive(run: str, who: int | str) -> str:
    """Liveliness token of a robot id, or of ``"field"``."""
    return f"{prefix(run)}/alive/{who}"


def everything(run: str) -> str:
    return f"{prefix(run)}/**"


def parse_alive(key: str) -> int | str | None:
    """The robot id (or "field") a liveliness key names, None if it is not one."""
    tail = key.rsplit("/", 1)[-1]
    if tail == "field":
        return tail
    return int(tail) if tail.isdigit() else None
