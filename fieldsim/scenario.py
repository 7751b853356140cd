"""Scenarios: map, noise, detection radius, sources and robot starts, plus their file format.

File format (JSON), accepted everywhere a scenario is asked for::

    {"map": [[0, 10], [0, 10]], "noise_std": 0.001, "found_radius": 0.4,
     "model": "gaussian",
     "sources": [{"position": [x, y], "variance": v, "weight": w}, ...],
     "robot_starts": [[x, y], ...], "name": "optional"}

``model`` (optional, default ``gaussian``) names the field model
(``fieldsim.models``), which says what a source's keys are and builds the field.

Validation is strict (unknown keys, non-finite numbers, off-map points are
errors) because a silently wrong scenario wastes a whole batch of runs.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import numbers
import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import fieldsim.models as models
from fieldsim.checks import Invalid, check_keys, number, pair
from fieldsim.models import Field, FieldModel, Positioned
from swarm.wire.geometry import Bounds, Point, on_map

__all__ = ["Scenario", "ScenarioError"]

_KEYS = ("map", "noise_std", "found_radius", "model", "sources", "robot_starts", "name")
_REQUIRED = ("map", "noise_std", "found_radius", "sources", "robot_starts")


MAX_ROBOTS = 128
"""Largest team: measured to 100 robots (in process a robot-iteration costs 11.6 ms there,
6.9 ms with 5 robots: bench/scaling.py, docs/scaling.md); as processes every robot is
one, so a machine holds as many as its cores keep up with."""
MAX_NOISE = 1e3
"""Largest noise_std: the field's values are O(1); far larger noise overflows to inf."""
MAX_NAME = 200
MAX_FILE_BYTES = 16 * 2**20
MAX_DEPTH = 32
"""A scenario file is read only if it is at most 16 MiB and nests at most 32 levels."""


class ScenarioError(ValueError):
    """A scenario is missing, unreadable or invalid; the message is one line."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


def _seq(value: Any, what: str) -> list[Any]:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (list, tuple)):
        raise Invalid(f"{what} must be a non-empty list")
    if not value:
        raise Invalid(f"{what} must be a non-empty list")
    return list(value)


def _fmt_map(m: Bounds) -> str:
    (x0, x1), (y0, y1) = m
    return f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]"


def _normalise(
    map_: Any,
    noise_std: Any,
    found_radius: Any,
    sources: Any,
    robot_starts: Any,
    name: Any,
    model: Any,
) -> dict[str, Any]:
    """Check every field and return them as plain floats/tuples (raises Invalid)."""
    if not isinstance(name, str) or not name or len(name) > MAX_NAME:
        raise Invalid(f"'name' must be a string of 1 to {MAX_NAME} characters, got {name!r:.80}")
    if not name.isprintable():
        raise Invalid(f"'name' must be printable (no control characters), got {name!r:.80}")
    if isinstance(map_, (str, bytes, Mapping)) or not isinstance(map_, (list, tuple)):
        raise Invalid("'map' must be [[xmin, xmax], [ymin, ymax]]")
    if len(map_) != 2:
        raise Invalid("'map' must be [[xmin, xmax], [ymin, ymax]]")
    m = (pair(map_[0], "'map' x range"), pair(map_[1], "'map' y range"))
    for axis, (lo, hi) in zip("xy", m, strict=True):
        if not lo < hi:
            raise Invalid(f"'map' {axis} range must have min < max, got [{lo:g}, {hi:g}]")
    noise = number(noise_std, "'noise_std'")
    if not 0 <= noise <= MAX_NOISE:
        raise Invalid(f"'noise_std' must be in [0, {MAX_NOISE:g}], got {noise:g}")
    radius = number(found_radius, "'found_radius'")
    if radius <= 0:
        raise Invalid(f"'found_radius' must be > 0, got {radius:g}")

    if not isinstance(model, str) or not model:
        raise Invalid(f"'model' must be the name of a field model, got {model!r}")
    kind = models.get(model)
    srcs: list[Positioned] = []
    for k, s in enumerate(_seq(sources, "'sources'")):
        try:
            src = kind.load_source(s)
        except Invalid as e:
            raise Invalid(f"source {k} {e}") from None
        p = src.position
        if not on_map(p, m):
            raise Invalid(f"source {k} ({p[0]:g}, {p[1]:g}) is off the map {_fmt_map(m)}")
        srcs.append(src)

    starts: list[Point] = []
    start_list = _seq(robot_starts, "'robot_starts'")
    if len(start_list) > MAX_ROBOTS:
        raise Invalid(f"'robot_starts' has {len(start_list)} robots; at most {MAX_ROBOTS}")
    for i, st in enumerate(start_list):
        p = pair(st, f"robot start {i}")
        if not on_map(p, m):
            raise Invalid(f"robot start {i} ({p[0]:g}, {p[1]:g}) is off the map {_fmt_map(m)}")
        starts.append(p)

    return {
        "map": m,
        "noise_std": noise,
        "found_radius": radius,
        "sources": tuple(srcs),
        "robot_starts": tuple(starts),
        "name": name,
        "model": model,
    }


@dataclass(frozen=True)
class Scenario:
    """Everything that defines one trial's ground truth; validated on construction.

    ``sources`` are the field model's source objects (``Source`` for ``gaussian``);
    each has a ``position`` on the map.
    """

    map: Bounds
    noise_std: float
    found_radius: float
    sources: tuple[Positioned, ...]
    robot_starts: tuple[Point, ...]
    name: str = "scenario"
    model: str = models.DEFAULT

    def __post_init__(self) -> None:
        try:
            fields = _normalise(
                self.map,
                self.noise_std,
                self.found_radius,
                self.sources,
                self.robot_starts,
                self.name,
                self.model,
            )
        except Invalid as e:
            raise ScenarioError(f"scenario {self.name!r}: {e}") from None
        for key, value in fields.items():
            object.__setattr__(self, key, value)

    @property
    def n_robots(self) -> int:
        """Number of robot starts, i.e. the team size this scenario runs with."""
        return len(self.robot_starts)

    @property
    def n_sources(self) -> int:
        """Number of sources to find."""
        return len(self.sources)

    @property
    def field_model(self) -> FieldModel:
        """The field model named by ``model``."""
        return models.get(self.model)

    def field(self) -> Field:
        """The noise-free chemical field of this scenario: points (..., 2) -> values (...)."""
        return self.field_model.field(self.sources)

    def sensor_range(self) -> tuple[float, float]:
        """What a sensor on this map can read, as its data sheet would say: the noise-free
        field's extremes (on a 129 x 129 grid and at the sources) widened by half their span
        and by six noise deviations.  A robot drops a peer's sample outside it as implausible:
        a broken sensor or a lie, never a reading."""
        (x0, x1), (y0, y1) = self.map
        gx, gy = np.meshgrid(np.linspace(x0, x1, 129), np.linspace(y0, y1, 129))
        points = np.concatenate(
            [np.column_stack([gx.ravel(), gy.ravel()]), [s.position for s in self.sources]]
        )
        values = np.asarray(self.field()(points), dtype=float)
        lo, hi = float(values.min()), float(values.max())
        margin = 0.5 * (hi - lo) + 6.0 * self.noise_std + 1e-9
        return lo - margin, hi + margin

    def source_near(self, where: tuple[float, float]) -> int | None:
        """The source nearest ``where`` if it is within the found radius, else None: which
        source a declaration from measurements found (it cannot know the field's ids)."""
        if not self.sources:
            return None
        d, k = min((math.dist(where, s.position), k) for k, s in enumerate(self.sources))
        return k if d <= self.found_radius else None

    def is_source(self, source: int, where: tuple[float, float]) -> bool:
        """Whether source ``source`` is at ``where`` (to a billionth of the map's size): a
        declaration the truth backs, not a faulty or hostile robot's invention."""
        if isinstance(source, bool) or not isinstance(source, int):
            return False
        if not 0 <= source < len(self.sources):
            return False
        side = max(hi - lo for lo, hi in self.map)
        return math.dist(where, self.sources[source].position) <= 1e-9 * side

    def with_robots(self, n: int) -> Scenario:
        """Same scenario with only the first ``n`` robot starts (never invents starts)."""
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise ScenarioError(f"number of robots must be an integer >= 1, got {n!r}")
        n = int(n)
        if n > self.n_robots:
            raise ScenarioError(
                f"scenario {self.name} has only {self.n_robots} robot starts; asked for {n} robots"
            )
        return dataclasses.replace(self, robot_starts=self.robot_starts[:n])

    def with_found_radius(self, d: float) -> Scenario:
        """Same scenario with found radius ``d`` (validated like any scenario)."""
        return dataclasses.replace(self, found_radius=d)

    def to_dict(self) -> dict[str, Any]:
        """The JSON file format (plain lists/floats), ready for ``json.dump``."""
        return {
            "name": self.name,
            "map": [list(self.map[0]), list(self.map[1])],
            "noise_std": self.noise_std,
            "found_radius": self.found_radius,
            "model": self.model,
            "sources": [self.field_model.source_dict(s) for s in self.sources],
            "robot_starts": [list(p) for p in self.robot_starts],
        }

    @classmethod
    def from_dict(
        cls, d: Any, origin: str = "scenario", *, default_name: str = "scenario"
    ) -> Scenario:
        """Build from the file format, raising ScenarioError prefixed with ``origin``."""
        try:
            if not isinstance(d, Mapping):
                raise Invalid(f"must be a JSON object, got {type(d).__name__}")
            check_keys(d, _KEYS, _REQUIRED)
            fields = _normalise(
                d["map"],
                d["noise_std"],
                d["found_radius"],
                d["sources"],
                d["robot_starts"],
                d.get("name", default_name),
                d.get("model", models.DEFAULT),
            )
        except Invalid as e:
            raise ScenarioError(f"{origin}: {e}") from None
        return cls(**fields)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Scenario:
        """Read a scenario file; a file without "name" is named after its stem."""
        p = Path(path)
        origin = f"scenario file {p}"
        try:
            text = read_capped(p, MAX_FILE_BYTES).decode("utf-8")
        except FileNotFoundError:
            raise ScenarioError(f"{origin}: not found") from None
        except (OSError, UnicodeDecodeError) as e:
            reason = getattr(e, "strerror", None) or str(e)
            raise ScenarioError(f"{origin}: cannot read ({reason})") from None
        except ValueError as e:
            raise ScenarioError(f"{origin}: {e}") from None
        return cls.from_dict(load_json(text, origin), origin, default_name=p.stem or "scenario")

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the scenario as JSON in the file format ``load`` reads."""
        text = json.dumps(self.to_dict(), indent=2, allow_nan=False)
        Path(path).write_text(text + "\n", encoding="utf-8")


def read_capped(path: Path, cap: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``cap`` of them (ValueError for a
    device, FIFO or directory, or a longer file).  The cap holds while reading, so a file
    that lies about its size, or grows, cannot make it read more; a FIFO is opened without
    blocking, so it cannot make it wait."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise ValueError("not a regular file")
    with os.fdopen(fd, "rb") as f:
        data = f.read(cap + 1)
    if len(data) > cap:
        raise ValueError(f"larger than {cap // 2**20} MiB")
    return data


def fingerprint(scenario: Scenario) -> str:
    """A short hash of everything in the scenario, e.g. so that an edited scenario file
    is not taken for a finished trial, or a field's memory for another scenario's."""
    text = json.dumps(scenario.to_dict(), sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_json(text: str, origin: str) -> Any:
    """``text`` parsed as JSON, or ScenarioError: too deeply nested (checked first, so the
    parser never recurses past :data:`MAX_DEPTH`), invalid, or an integer too long."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    if deepest > MAX_DEPTH:
        raise ScenarioError(f"{origin}: JSON nested {deepest} levels deep; at most {MAX_DEPTH}")
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise ScenarioError(
            f"{origin}: invalid JSON at line {e.lineno} column {e.colno}: {e.msg}"
        ) from None
    except ValueError as e:  # e.g. an integer beyond Python's digit limit
        raise ScenarioError(f"{origin}: invalid JSON ({e})") from None
