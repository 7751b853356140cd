"""Bodies chosen by name: one module (one file) a body, found as transports are
(:mod:`swarm.plugins`: built-in, an installed plug-in of the entry-point group
``dias.bodies``, or an importable module path).

A body module has two functions:

``add_arguments(parser)``
    adds the body's own command-line options to ``dias-agent``'s parser;
``open_body(args, robot_id, start, grid, transport, settings)``
    returns the robot's :class:`agent.body.Body` at ``start`` (metres), from the parsed
    ``args``, for the brain that plans on ``grid`` and talks over ``transport``.
"""

from __future__ import annotations

from typing import Any

from swarm.plugins import Kind, PartNotFound

ENTRY_POINT_GROUP = "dias.bodies"
DEFAULT = "sim"


class BodyNotFound(PartNotFound):
    """No body of that name, or what the name gives is not a body; one line."""


KIND = Kind(
    "body", __name__, tuple(__path__), ENTRY_POINT_GROUP, ("add_arguments", "open_body"),
    BodyNotFound,
)  # fmt: skip


def builtin_names() -> list[str]:
    """The built-in bodies: the modules of this package."""
    return KIND.builtin_names()


def load(name: str) -> Any:
    """The body module called ``name``: built-in, else plug-in, else module path."""
    return KIND.load(name)


__all__ = ["DEFAULT", "ENTRY_POINT_GROUP", "BodyNotFound", "builtin_names", "load"]
