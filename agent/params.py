"""Tunables as plain-data constructor parameters, reachable by name from ``-p``.

A policy (or a seeker, or a settings dataclass) keeps every constructor
parameter under an attribute of the same name, as scikit-learn's estimators
do.  That alone makes it introspectable: :func:`tunables` lists its
parameters by dotted path (``beta``, ``mpc.horizon``, ``seeker.search.steps``),
:func:`with_overrides` rebuilds it with some of them changed, parsed from
strings by the type of their current value.  Every value is checked by its owner's constructor, so a
bad ``-p`` fails when it is parsed, before any work starts.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Iterable, Mapping
from typing import Any

Leaf = bool | int | float | str | tuple | None


def _parameters(cls: type) -> list[inspect.Parameter]:
    """``cls.__init__``'s named parameters; where it passes ``**kwargs`` on, its base
    class's too (a subclass adds parameters without repeating its parent's)."""
    out: list[inspect.Parameter] = []
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        params = list(inspect.signature(init).parameters.values())[1:]
        named = (p for p in params if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD))
        out.extend(p for p in named if p.name not in {q.name for q in out})
        if not any(p.kind == p.VAR_KEYWORD for p in params):
            break
    return out


def _names(obj: Any) -> list[str]:
    """The constructor parameters of ``obj``: dataclass fields, or ``__init__``'s names."""
    if dataclasses.is_dataclass(obj):
        return [f.name for f in dataclasses.fields(obj) if f.init]
    return [p.name for p in _parameters(type(obj))]


def _tunable_names(obj: Any) -> list[str]:
    """The parameters with a default: the ones a user may set (the others are inputs,
    like the oracle's true sources)."""
    if dataclasses.is_dataclass(obj):
        return _names(obj)
    return [p.name for p in _parameters(type(obj)) if p.default is not inspect.Parameter.empty]


def get_params(obj: Any) -> dict[str, Any]:
    """Every constructor parameter's current value."""
    try:
        return {n: getattr(obj, n) for n in _names(obj)}
    except AttributeError as e:
        raise ValueError(
            f"{type(obj).__name__}: keep each constructor parameter under an attribute of the "
            f"same name ({e})"
        ) from None


def _rebuild(obj: Any, changes: Mapping[str, Any]) -> Any:
    if dataclasses.is_dataclass(obj):
        return dataclasses.replace(obj, **changes)
    return type(obj)(**{**get_params(obj), **changes})


def _is_component(value: Any) -> bool:
    """A nested object (a settings dataclass, a seeker), not a plain value."""
    return not isinstance(value, type) and not isinstance(value, Leaf)


def tunables(obj: Any) -> dict[str, Leaf]:
    """Every tunable leaf by dotted path, e.g. ``{"beta": 2.0, "mpc.horizon": 10, ...}``."""
    return {name: value for name, value, _ in described(obj)}


def meaning(cls: type, name: str) -> str:
    """The one-line meaning of ``cls``'s parameter ``name``: the ``meanings`` a class of its
    MRO declares for it, or ``""``."""
    for klass in cls.__mro__:
        said = klass.__dict__.get("meanings", {})
        if name in said:
            return said[name]
    return ""


def described(obj: Any, prefix: str = "") -> list[tuple[str, Leaf, str]]:
    """Every tunable leaf as (dotted path, current value, meaning), depth first."""
    out: list[tuple[str, Leaf, str]] = []
    params = get_params(obj)
    for name in _tunable_names(obj):
        value = params[name]
        if _is_component(value):
            out.extend(described(value, f"{prefix}{name}."))
        else:
            out.append((prefix + name, value, meaning(type(obj), name)))
    return out


def parse_value(raw: str, current: Leaf, name: str) -> Leaf:
    """``raw`` as the type of ``current`` (bool, int, float, str, or a tuple of floats)."""
    try:
        if isinstance(current, bool):
            if raw.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return raw.lower() in ("true", "1")
        if isinstance(current, int):
            return int(raw)
        if isinstance(current, float) or current is None:
            return float(raw)
        if isinstance(current, tuple):
            return tuple(float(x) for x in raw.split(","))
        return raw
    except ValueError:
        kind = "number" if current is None else type(current).__name__
        raise ValueError(f"{name}={raw!r}: not a valid {kind}") from None


def split_assignment(item: str) -> tuple[str, str]:
    """``"name=value"`` -> (name, value), stripped."""
    name, sep, raw = item.partition("=")
    if not sep or not name.strip():
        raise ValueError(f"{item!r} is not of the form name=value")
    return name.strip(), raw.strip()


def with_overrides(obj: Any, assignments: Iterable[tuple[str, str]], owner: str) -> Any:
    """``obj`` rebuilt with the dotted-path ``(name, raw value)`` assignments applied;
    ValueError names an unknown parameter and lists the known ones."""
    known = tunables(obj)
    nested: dict[str, list[tuple[str, str]]] = {}
    changes: dict[str, Any] = {}
    for name, raw in assignments:
        if name not in known:
            raise ValueError(f"{owner} has no parameter {name!r} (it has: {', '.join(known)})")
        head, _, rest = name.partition(".")
        if rest:
            nested.setdefault(head, []).append((rest, raw))
        else:
            changes[head] = parse_value(raw, known[name], name)
    for head, items in nested.items():
        changes[head] = with_overrides(getattr(obj, head), items, f"{owner} {head}")
    return _rebuild(obj, changes) if changes else obj


# -- checks for constructors ------------------------------------------------------------------


def _number(owner: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{owner}: {name} must be a finite number, got {value!r}")
    return float(value)


def finite(owner: str, **values: Any) -> None:
    """Each value is a finite number."""
    for name, value in values.items():
        _number(owner, name, value)


def positive(owner: str, **values: Any) -> None:
    """Each value is a finite number > 0."""
    for name, value in values.items():
        if not _number(owner, name, value) > 0:
            raise ValueError(f"{owner}: {name} must be > 0, got {value!r}")


def non_negative(owner: str, **values: Any) -> None:
    """Each value is a finite number >= 0."""
    for name, value in values.items():
        if not _number(owner, name, value) >= 0:
            raise ValueError(f"{owner}: {name} must be >= 0, got {value!r}")


WHOLE_MAX = 100_000
"""No integer tunable needs more; a bound on each keeps a typo from running for ever."""


def whole(owner: str, minimum: int, maximum: int = WHOLE_MAX, **values: Any) -> None:
    """Each value is an integer in ``minimum..maximum``."""
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise ValueError(f"{owner}: {name} must be an integer >= {minimum}, got {value!r}")
        if value > maximum:
            raise ValueError(f"{owner}: {name} must be at most {maximum}, got {value!r}")


def one_of(owner: str, name: str, value: Any, allowed: Iterable[str]) -> None:
    """``value`` is one of ``allowed``."""
    allowed = tuple(allowed)
    if value not in allowed:
        raise ValueError(f"{owner}: {name} must be one of {', '.join(allowed)}, got {value!r}")
