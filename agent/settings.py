"""Every tunable of a robot, named, with the paper's value as its default.

Where the paper and the authors' code disagree the choice is a setting:

=================  ======================  ========================  =========
setting            paper                   authors' code             default
=================  ======================  ========================  =========
``lcb_spread``     ``var`` (mu - beta s^2) ``std`` (mu - beta s)     ``std``
``eid_spread``     ``var`` (sqrt(s^2+g))   ``std`` (sqrt(s+g))       ``std``
``weights``        ``paper`` (1+|k|^2)^-3/2 ``authors`` exp(-0.8|k|) ``paper``
``found_rule``     ``paper`` (any sample)  ``authors`` (seeking)     ``authors``
=================  ======================  ========================  =========

The spreads default to the authors' ``std`` because their figures were made
with it (with ``var`` the LCB term is ~100x smaller and the threshold decides
alone); ``found_rule`` defaults to theirs so that iteration counts compare.
The basis normalisation and real multi-round consensus follow the paper and
fix the authors' defects; see docs/algorithm.md.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from agent.estimate.gp import GPSettings

DEFAULT_MAX_ITERS = 1000
"""The authors' iteration cap."""

SPREADS = ("std", "var")
WEIGHTS = ("paper", "authors")
FOUND_RULES = ("authors", "paper")


@dataclass(frozen=True)
class Settings:
    """A robot's algorithm settings (map units are metres)."""

    # hybrid controller: potential source identification
    beta: float = 2.0
    lcb_spread: str = "std"
    tau0: float = 0.15
    tau_decay: float = 0.002
    warmup: int = 5
    found_ignore_radius: float = 1.0
    stuck_step: float = 0.1
    stuck_count: int = 3
    stuck_radius: float = 0.1
    # active sensing: EID and multi-robot ergodic control
    alpha: float = 2.0
    eid_spread: str = "std"
    modes: int = 10
    weights: str = "paper"
    ergodic_horizon: int = 15
    ergodic_r: float = 0.01
    barrier_weight: float = 100.0
    consensus_rounds: int = 5
    # source seeking
    mpc_horizon: int = 10
    mpc_r: float = 0.01
    # estimation
    grid_size: int = 50
    gp: GPSettings = field(default_factory=GPSettings)
    # the found rule (d, the found radius, is the scenario's)
    found_rule: str = "authors"
    found_radius: float | None = None
    # messaging: how long a robot waits for a peer in one phase, seconds
    timeout: float = 5.0

    def __post_init__(self) -> None:
        for name, allowed in (
            ("lcb_spread", SPREADS),
            ("eid_spread", SPREADS),
            ("weights", WEIGHTS),
            ("found_rule", FOUND_RULES),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"setting {name} must be one of {', '.join(allowed)}")
        positive = (
            "beta",
            "alpha",
            "modes",
            "ergodic_horizon",
            "mpc_horizon",
            "grid_size",
            "ergodic_r",
            "mpc_r",
            "timeout",
            "stuck_count",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"setting {name} must be > 0")
        for name in (
            "warmup",
            "consensus_rounds",
            "tau_decay",
            "found_ignore_radius",
            "stuck_step",
            "stuck_radius",
            "barrier_weight",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"setting {name} must be >= 0")
        if self.found_radius is not None and not self.found_radius > 0:
            raise ValueError("setting found_radius must be > 0")

    def tau(self, t: int) -> float:
        """The decaying source threshold tau(t)."""
        return self.tau0 - self.tau_decay * t

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Settings:
        d = dict(d)
        gp = GPSettings(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in d.pop("gp", {}).items()}
        )
        return cls(gp=gp, **d)

    def with_overrides(self, assignments: list[str]) -> Settings:
        """Apply ``name=value`` strings (``gp.max_iter=10`` reaches the GP settings)."""
        top: dict[str, Any] = {}
        gp: dict[str, Any] = {}
        for item in assignments:
            name, sep, raw = item.partition("=")
            name = name.strip()
            if not sep:
                raise ValueError(f"setting {item!r} is not of the form name=value")
            target, owner = (gp, GPSettings) if name.startswith("gp.") else (top, Settings)
            key = name.removeprefix("gp.")
            fields = {f.name: f for f in dataclasses.fields(owner)}
            if key not in fields or key == "gp":
                raise ValueError(f"unknown setting {name!r}")
            target[key] = _parse(
                raw.strip(), getattr(self.gp if owner is GPSettings else self, key), name
            )
        return dataclasses.replace(self, gp=dataclasses.replace(self.gp, **gp), **top)


def _parse(raw: str, current: Any, name: str) -> Any:
    try:
        if isinstance(current, bool):
            if raw.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return raw.lower() in ("true", "1")
        if isinstance(current, int):
            return int(raw)
        if isinstance(current, float) or (current is None and name == "found_radius"):
            return float(raw)
        if isinstance(current, tuple):
            return tuple(float(x) for x in raw.split(","))
        return raw
    except ValueError:
        raise ValueError(f"setting {name}={raw!r}: not a valid {type(current).__name__}") from None
