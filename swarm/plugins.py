"""Parts chosen by name (transports, bodies): one module, one file, a part.

A *kind* of part is a package of built-in modules, an entry-point group for installed
plug-ins, and the functions each part's module must have.  :meth:`Kind.load` resolves a
name, in this order, to

1. a built-in: the module ``<package>.<name>``;
2. an installed plug-in: the entry point ``<name>`` of the kind's group
   (``[project.entry-points."dias.transports"] mine = "my_pkg.my_transport"``);
3. an importable module path, e.g. ``my_transport`` for a file ``my_transport.py`` on
   ``PYTHONPATH``, or ``my_pkg.my_transport``.
"""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

from swarm.cliutil import one_line


class PartNotFound(ValueError):
    """No part of that name, or what the name gives is not a part of the kind; one line."""


@dataclass(frozen=True)
class Kind:
    """One kind of part: its name (``transport``), its built-ins' package and folder, its
    entry-point group and the functions a part must have."""

    name: str
    package: str
    path: tuple[str, ...]
    group: str
    interface: tuple[str, ...]
    error: type[PartNotFound] = PartNotFound

    def builtin_names(self) -> list[str]:
        """The built-ins: the package's modules."""
        found = pkgutil.iter_modules(list(self.path))
        return sorted(m.name for m in found if not m.name.startswith("_"))

    def plugin_names(self) -> list[str]:
        """The installed plug-ins' names."""
        return sorted({ep.name for ep in entry_points(group=self.group)})

    def load(self, name: str) -> Any:
        """The part called ``name``: built-in, else plug-in, else module path."""
        if name in self.builtin_names():
            part = self._import(f"{self.package}.{name}", name)
        else:
            found = [ep for ep in entry_points(group=self.group) if ep.name == name]
            if found:
                try:
                    part = found[0].load()
                except Exception as e:
                    raise self.error(
                        f"{name!r}: cannot load plug-in {found[0].value}: {one_line(e)}"
                    ) from None
            else:
                part = self._import_path(name)
        missing = [f for f in self.interface if not callable(getattr(part, f, None))]
        if missing:
            raise self.error(
                f"{name!r} is not a {self.name} backend (it has no "
                f"{' or '.join(f + '()' for f in missing)})"
            )
        return part

    def _import_path(self, name: str) -> Any:
        if not all(part.isidentifier() for part in name.split(".")):
            raise self.error(self._unknown(name))
        try:
            spec = importlib.util.find_spec(name)
        except ImportError:  # a parent package is missing
            spec = None
        except Exception as e:  # importing a parent package failed
            raise self.error(f"{name!r}: cannot import it: {one_line(e)}") from None
        if spec is None:
            raise self.error(self._unknown(name))
        return self._import(name, name)

    def _import(self, module: str, name: str) -> Any:
        try:
            return importlib.import_module(module)
        except Exception as e:
            raise self.error(f"{name!r}: cannot import {module}: {one_line(e)}") from None

    def _unknown(self, name: str) -> str:
        plugins = self.plugin_names()
        return (
            f"no {self.name} {name!r}: not built in ({', '.join(self.builtin_names())}), "
            + (f"not a plug-in ({', '.join(plugins)})" if plugins else "no plug-in of that name")
            + ", and no module of that name to import (is its folder on PYTHONPATH?)"
        )


__all__ = ["Kind", "PartNotFound"]
