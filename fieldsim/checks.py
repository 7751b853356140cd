"""Value checks shared by the scenario loader and the field models.

Each raises :class:`Invalid` with a one-line problem that names the value
(``what``) but not where it sits; the caller adds the where ("source 2 ",
"scenario file x.json: ") and turns it into a ScenarioError.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any

__all__ = ["Invalid", "check_keys", "number", "pair", "positive"]


class Invalid(ValueError):
    """A problem with one value, described without the 'where' prefix."""


def number(value: Any, what: str) -> float:
    """``value`` as a finite float (bools and strings are not numbers)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise Invalid(f"{what} must be a number, got {str(value)[:40]!r}")
    try:
        v = float(value)
    except OverflowError:  # an integer like 10**400: JSON has no size limit on integers
        raise Invalid(
            f"{what} must be finite, got an integer of {len(str(value))} digits"
        ) from None
    if not math.isfinite(v):
        raise Invalid(f"{what} must be finite, got {v}")
    return v


def positive(value: Any, what: str) -> float:
    """``value`` as a finite float > 0."""
    v = number(value, what)
    if v <= 0:
        raise Invalid(f"{what} must be > 0, got {v:g}")
    return v


def pair(value: Any, what: str) -> tuple[float, float]:
    """``value`` as a pair of finite floats, e.g. a point ``[x, y]``."""
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__"):
        raise Invalid(f"{what} must be a pair [a, b], got {value!r}")
    if len(value) != 2:
        raise Invalid(f"{what} must be a pair [a, b], got {len(value)} values")
    return number(value[0], what), number(value[1], what)


def check_keys(d: Mapping[Any, Any], allowed: tuple[str, ...], required: tuple[str, ...]) -> None:
    """Reject unknown keys (typos) first, then missing ones, naming them."""
    unknown = sorted(str(k) for k in d if k not in allowed)
    if unknown:
        raise Invalid(
            f"has unknown key(s) {', '.join(map(repr, unknown))}; "
            f"expected {', '.join(map(repr, allowed))}"
        )
    missing = [k for k in required if k not in d]
    if missing:
        raise Invalid(f"is missing key(s) {', '.join(map(repr, missing))}")
