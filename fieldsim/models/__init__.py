"""Field models by name: what a scenario file's ``"model"`` key picks (default ``gaussian``).

A new field model is one file that builds a :class:`FieldModel` (see
``fieldsim/models/interface.py``; ``gaussian.py`` is the built-in one) plus one
registration line, ``register(MODEL)``.  Installed packages can instead
declare theirs under the ``dias.fields`` entry-point group
(``docs/plugins.md``); a plug-in is imported only when a scenario asks for its
name, and it cannot replace a registered model.
"""

from __future__ import annotations

from importlib.metadata import entry_points

from fieldsim.checks import Invalid, number, pair, positive
from fieldsim.models import gaussian
from fieldsim.models.interface import Field, FieldModel, Positioned

__all__ = [
    "DEFAULT",
    "ENTRY_POINT_GROUP",
    "Field",
    "FieldModel",
    "Invalid",
    "Positioned",
    "get",
    "names",
    "number",
    "pair",
    "positive",
    "register",
]

DEFAULT = "gaussian"
"""The model of a scenario file without a ``"model"`` key."""

ENTRY_POINT_GROUP = "dias.fields"

_REGISTERED: dict[str, FieldModel] = {}


def register(model: FieldModel) -> FieldModel:
    """Make ``model`` available under ``model.name``; registering it again is a no-op."""
    if not isinstance(model, FieldModel):
        raise TypeError(f"register() takes a FieldModel, got {type(model).__name__}")
    have = _REGISTERED.setdefault(model.name, model)
    if have != model:
        raise ValueError(f"another field model is already registered as {model.name!r}")
    return model


register(gaussian.MODEL)


def names() -> tuple[str, ...]:
    """Every model a scenario can name: the registered ones and installed plug-ins."""
    return tuple(sorted({*_REGISTERED, *(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP))}))


def get(name: str) -> FieldModel:
    """The model called ``name``, loading an installed plug-in on first use (raises Invalid)."""
    if name in _REGISTERED:
        return _REGISTERED[name]
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name != name:
            continue
        try:
            model = ep.load()
        except Exception as e:
            raise Invalid(
                f"field model {name!r} (plug-in {ep.value}) failed to load: {type(e).__name__}: {e}"
            ) from None
        if not isinstance(model, FieldModel) or model.name != name:
            raise Invalid(f"plug-in {ep.value} is not a FieldModel named {name!r}")
        return register(model)
    raise Invalid(f"unknown field model {name!r}; known models: {', '.join(map(repr, names()))}")
