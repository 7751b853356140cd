"""What a field model is: its sources as a scenario file spells them, and the field they make.

A field model is a :class:`FieldModel` value built from four things:

- ``name``: what a scenario file's ``"model"`` key says to pick it;
- ``source_type``: a frozen dataclass, one instance per source, with a
  ``position`` field (a point on the map: the detector, the oracle and the
  scores use it); its fields are the keys of a source in a file, all required;
- ``parse``: the values of those keys -> a validated ``source_type``; it raises
  :class:`~fieldsim.checks.Invalid` (the helpers of ``fieldsim.checks`` do)
  with a one-line problem such as ``"radius must be > 0, got -1"``;
- ``field``: the tuple of sources -> the field, a callable taking points of
  shape (..., 2) to values of shape (...).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from fieldsim.checks import Invalid, check_keys

__all__ = ["Field", "FieldModel", "Positioned"]

Field = Callable[[ArrayLike], np.ndarray]
"""A noise-free field: points of shape (..., 2) -> values of shape (...)."""

_NAME = re.compile(r"[A-Za-z0-9_.-]+")


class Positioned(Protocol):
    """What every source of every model has: where it is, in metres."""

    @property
    def position(self) -> tuple[float, float]: ...


@dataclass(frozen=True)
class FieldModel:
    """One kind of field; see the module docstring for what each part must be."""

    name: str
    source_type: type
    parse: Callable[[Mapping[str, Any]], Any]
    field: Callable[[tuple[Any, ...]], Field]

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.fullmatch(self.name):
            raise ValueError(f"a field model name is letters, digits, _ . -; got {self.name!r}")
        if not (isinstance(self.source_type, type) and dataclasses.is_dataclass(self.source_type)):
            raise TypeError(f"field model {self.name!r}: source_type must be a dataclass")
        if "position" not in self.source_keys:
            raise TypeError(f"field model {self.name!r}: its sources need a 'position' field")
        if not (callable(self.parse) and callable(self.field)):
            raise TypeError(f"field model {self.name!r}: parse and field must be callable")

    @property
    def source_keys(self) -> tuple[str, ...]:
        """The keys of one source in a scenario file, in the order files are written."""
        return tuple(f.name for f in dataclasses.fields(self.source_type) if f.init)

    def load_source(self, value: Any) -> Any:
        """A validated source from a file object or a ``source_type`` instance (raises Invalid)."""
        keys = self.source_keys
        if isinstance(value, self.source_type):
            value = {k: getattr(value, k) for k in keys}
        elif isinstance(value, Mapping):
            check_keys(value, keys, keys)
        else:
            raise Invalid(f"must be an object with {', '.join(keys)}")
        source = self.parse(value)
        if not isinstance(source, self.source_type):
            raise TypeError(
                f"field model {self.name!r}: parse returned a {type(source).__name__}, "
                f"not a {self.source_type.__name__}"
            )
        return source

    def source_dict(self, source: Any) -> dict[str, Any]:
        """One source in the file format (tuples as lists), ready for ``json.dump``."""
        return {k: _plain(getattr(source, k)) for k in self.source_keys}


def _plain(value: Any) -> Any:
    return [_plain(v) for v in value] if isinstance(value, (tuple, list)) else value
