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

:func:`load` resolves a name, in this order, to

1. a built-in backend: the module ``swarm.transports.<name>`` (``zenoh``);
2. an installed plug-in: the entry point ``<name>`` of the group ``dias.transports``
   (``[project.entry-points."dias.transports"] mine = "my_pkg.my_transport"``);
3. an importable module path, e.g. ``my_transport`` for a file ``my_transport.py`` on
   ``PYTHONPATH``, or ``my_pkg.my_transport``.
"""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
from importlib.metadata import entry_points
from typing import Any

from swarm.cliutil import one_line

ENTRY_POINT_GROUP = "dias.transports"
DEFAULT = "zenoh"
INTERFACE = ("add_arguments", "open_transport")


class TransportNotFound(ValueError):
    """No backend of that name, or what the name gives is not a backend; one line."""


def builtin_names() -> list[str]:
    """The built-in backends: the modules of this package."""
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))


def plugin_names() -> list[str]:
    """The installed plug-ins' names (entry-point group ``dias.transports``)."""
    return sorted({ep.name for ep in entry_points(group=ENTRY_POINT_GROUP)})


def load(name: str) -> Any:
    """The backend called ``name``: built-in, else plug-in, else module path."""
    if name in builtin_names():
        backend = _import(f"{__name__}.{name}", name)
    else:
        found = [ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == name]
        if found:
            try:
                backend = found[0].load()
            except Exception as e:
                raise TransportNotFound(
                    f"{name!r}: cannot load plug-in {found[0].value}: {one_line(e)}"
                ) from None
        else:
            backend = _import_path(name)
    missing = [f for f in INTERFACE if not callable(getattr(backend, f, None))]
    if missing:
        raise TransportNotFound(
            f"{name!r} is not a transport backend (it has no "
            f"{' or '.join(f + '()' for f in missing)})"
        )
    return backend


def _import_path(name: str) -> Any:
    if not all(part.isidentifier() for part in name.split(".")):
        raise TransportNotFound(_unknown(name))
    try:
        spec = importlib.util.find_spec(name)
    except ImportError:  # a parent package is missing
        spec = None
    except Exception as e:  # importing a parent package failed
        raise TransportNotFound(f"{name!r}: cannot import it: {one_line(e)}") from None
    if spec is None:
        raise TransportNotFound(_unknown(name))
    return _import(name, name)


def _import(module: str, name: str) -> Any:
    try:
        return importlib.import_module(module)
    except Exception as e:
        raise TransportNotFound(f"{name!r}: cannot import {module}: {one_line(e)}") from None


def _unknown(name: str) -> str:
    plugins = plugin_names()
    return (
        f"no transport {name!r}: not built in ({', '.join(builtin_names())}), "
        + (f"not a plug-in ({', '.join(plugins)})" if plugins else "no plug-in of that name")
        + ", and no module of that name to import (is its folder on PYTHONPATH?)"
    )


__all__ = [
    "DEFAULT",
    "ENTRY_POINT_GROUP",
    "TransportNotFound",
    "builtin_names",
    "load",
    "plugin_names",
]
