"""Transports chosen by name: one module (one file) a transport.

A *backend* is any module (or object) with two functions:

``add_arguments(parser)``
    adds the backend's own command-line options to an argparse parser;
``open_transport(args, spec)``
    returns a :class:`~swarm.link.transport.Transport`, not yet joined, from the parsed
    ``args`` (its own options and everything else of the command line) for the
    :class:`~swarm.link.transport.RobotSpec` ``spec`` (robot id, team size, map bounds, loss
    model, how long joining may wait to be connected).  The caller joins and leaves
    with ``async with``.

:func:`load` resolves a name as :mod:`swarm.plugins` says: a built-in backend (the
module ``swarm.transports.<name>``: ``zenoh``), an installed plug-in of the entry-point
group ``dias.transports``, or an importable module path (``my_transport`` for a file on
``PYTHONPATH``).
"""

from __future__ import annotations

from typing import Any

from swarm.plugins import Kind, PartNotFound

ENTRY_POINT_GROUP = "dias.transports"
DEFAULT = "zenoh"
INTERFACE = ("add_arguments", "open_transport")


class TransportNotFound(PartNotFound):
    """No backend of that name, or what the name gives is not a backend; one line."""


KIND = Kind("transport", __name__, tuple(__path__), ENTRY_POINT_GROUP, INTERFACE, TransportNotFound)


def builtin_names() -> list[str]:
    """The built-in backends: the modules of this package."""
    return KIND.builtin_names()


def plugin_names() -> list[str]:
    """The installed plug-ins' names (entry-point group ``dias.transports``)."""
    return KIND.plugin_names()


def load(name: str) -> Any:
    """The backend called ``name``: built-in, else plug-in, else module path."""
    return KIND.load(name)


__all__ = [
    "DEFAULT",
    "ENTRY_POINT_GROUP",
    "TransportNotFound",
    "builtin_names",
    "load",
    "plugin_names",
]
