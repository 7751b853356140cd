"""The run file: one TOML file that describes a whole run, read by every command.

A run on several machines otherwise repeats about ten options on every process.
With ``--config FILE`` each command takes its own from the file, as command-line
tokens put before the user's, so the file goes through the same checks as a
command line (range, type, finite), and any flag given overrides the file's.
The format is in docs/runtime.md; deploy/*.toml are examples.

The file knows nothing of what the options mean: it maps its tables onto flags
(:data:`SECTIONS`), and says which process runs on which host.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

MAX_BYTES = 1 << 20
"""A run file is a page of settings; anything larger is refused before it is parsed."""

LOCAL_HOST = "local"
"""The host of a process whose entry names none."""

# table -> key -> (flag, kind); kind: "value", "path" (relative to the file), "flag" (a bool)
SECTIONS: dict[str, dict[str, tuple[str, str]]] = {
    "scenario": {
        "set": ("--set", "value"),
        "trial": ("--trial", "value"),
        "file": ("--scenario", "path"),
        "random_sources": ("--random-sources", "value"),
        "robots": ("--robots", "value"),
        "seed": ("--seed", "value"),
    },
    "algorithm": {
        "policy": ("--policy", "value"),
        "max_iters": ("--max-iters", "value"),
        "preset": ("--preset", "value"),
        "found_rule": ("--found-rule", "value"),
        "stop": ("--stop", "value"),
    },
    "swarm": {
        "start_timeout": ("--start-timeout", "value"),
        "min_robots": ("--min-robots", "value"),
        "period": ("--period", "value"),
    },
}
NETWORK = {
    "mode": ("--mode", "value"),
    "listen": ("--listen", "list"),
    "connect": ("--connect", "list"),
    "zenoh_config": ("--zenoh-config", "path"),
}
ENTRY_KEYS = {"host", "args", *NETWORK}
TOP_KEYS = {"run", "out", "certs", "insecure", "hosts", *SECTIONS}
PROCESS_TABLES = {"field", "recorder", "robots", "robot", "router", "ros2_robot"}
EXCLUSIVE = ({"--set", "--scenario", "--random-sources"}, {"--set", "--trial"})
"""Flags of one choice: given on the command line, the file's others of the group go too
(``--scenario F`` drops the file's set and trial; ``--trial 3`` alone keeps its set)."""
ALIASES = {"-p": "--param"}


class RunFileError(ValueError):
    """A run file that cannot be used; the message is one line, naming the file."""


@dataclass(frozen=True)
class Entry:
    """One process of the run: where it runs, its network options and extra arguments."""

    host: str
    network: dict[str, Any] = field(default_factory=dict)
    args: tuple[str, ...] = ()


@dataclass(frozen=True)
class RunFile:
    """A parsed, checked run file (:func:`load`)."""

    path: Path
    data: dict[str, Any]

    @property
    def run(self) -> str | None:
        return self.data.get("run")

    @property
    def insecure(self) -> bool:
        return bool(self.data.get("insecure", False))

    def resolve(self, value: str) -> Path:
        """A path of the file, relative to the file's folder."""
        p = Path(value).expanduser()
        return (p if p.is_absolute() else self.path.parent / p).resolve()

    @property
    def out(self) -> Path | None:
        return None if "out" not in self.data else self.resolve(self.data["out"])

    def certs(self, host: str) -> Path | None:
        """``host``'s certificates: ``[hosts.<host>] certs``, else the bundle
        ``<certs>/hosts/<host>`` (dias-certs --bundle) if there is one, else ``<certs>``."""
        own = self.data.get("hosts", {}).get(host, {}).get("certs")
        if own is not None:
            return self.resolve(own)
        if "certs" not in self.data:
            return None
        base = self.resolve(self.data["certs"])
        bundle = base / "hosts" / host
        return bundle if bundle.is_dir() else base

    def field(self) -> Entry | None:
        return self._entry(self.data.get("field"))

    def recorder(self) -> Entry | None:
        return self._entry(self.data.get("recorder"))

    def routers(self) -> dict[str, Entry]:
        return {r["name"]: self._entry(r) for r in self.data.get("router", [])}

    def robot(self, robot_id: int) -> Entry:
        """Robot ``robot_id``'s entry: ``[robots]`` (every robot), overridden key by key by its
        own ``[[robot]]`` (lists too: a robot's own connect replaces the common one)."""
        common = dict(self.data.get("robots", {}))
        own = next((r for r in self.data.get("robot", []) if r["id"] == robot_id), {})
        args = [*common.get("args", []), *own.get("args", [])]
        merged = {**common, **{k: v for k, v in own.items() if k != "id"}, "args": args}
        return self._entry(merged)

    def ros2_robot(self, robot_id: int) -> Entry:
        """The simulated ROS 2 robot (dias-ros2-robot) that agent ``robot_id`` drives."""
        own = next(r for r in self.data.get("ros2_robot", []) if r["id"] == robot_id)
        return self._entry({k: v for k, v in own.items() if k != "id"})

    def ros2_robot_ids(self) -> list[int]:
        return sorted(r["id"] for r in self.data.get("ros2_robot", []))

    def for_ros2_robot(self, robot_id: int) -> list[str]:
        if robot_id not in self.ros2_robot_ids():
            raise RunFileError(f"--config {self.path}: no [[ros2_robot]] id {robot_id}")
        entry = self.ros2_robot(robot_id)
        return self._named() + self.section_tokens("scenario") + self.entry_tokens(entry)

    def robot_ids(self) -> list[int]:
        """The ids with a ``[[robot]]`` entry of their own."""
        return sorted(r["id"] for r in self.data.get("robot", []))

    def _entry(self, table: Mapping[str, Any] | None) -> Entry | None:
        if table is None:
            return None
        network = {k: table[k] for k in NETWORK if k in table}
        return Entry(table.get("host", LOCAL_HOST), network, tuple(table.get("args", ())))

    def hosts(self, n_robots: int) -> list[str]:
        """Every host that runs a process of a run of ``n_robots``, in the file's order (a
        field or recorder without a table runs on the local host, as dias-launch starts
        them)."""
        local = Entry(LOCAL_HOST)
        entries = [self.field() or local, self.recorder() or local, *self.routers().values()]
        entries += [self.ros2_robot(i) for i in self.ros2_robot_ids()]
        entries += [self.robot(i) for i in range(n_robots)]
        return list(dict.fromkeys(e.host for e in entries))

    def names_endpoints(self) -> bool:
        """Whether any process of the file has a listen or connect endpoint."""
        entries = [self.field(), self.recorder(), *self.routers().values()]
        entries += [self.robot(i) for i in [*self.robot_ids(), -1]]
        return any(e is not None and {"listen", "connect"} & set(e.network) for e in entries)

    def prefix(self, host: str) -> list[str]:
        """``[hosts.<host>] prefix``: what the one-machine launcher puts before each of that
        host's commands (``ip netns exec NS``: the host is a network namespace)."""
        return list(self.data.get("hosts", {}).get(host, {}).get("prefix", []))

    # -- command-line tokens -------------------------------------------------------
    def section_tokens(self, *sections: str) -> list[str]:
        """The flags of ``sections`` (scenario, algorithm, swarm); ``algorithm.params``
        becomes ``-p NAME=VALUE``."""
        out: list[str] = []
        for name in sections:
            table = self.data.get(name, {})
            for key, (flag, kind) in SECTIONS[name].items():
                if key in table:
                    out += _tokens(flag, kind, table[key], self)
            if name == "algorithm":
                for key, value in table.get("params", {}).items():
                    out += ["-p", f"{key}={_text(value)}"]
        return out

    def entry_tokens(self, entry: Entry) -> list[str]:
        """An entry's network flags, its host's --certs, and its extra arguments."""
        out: list[str] = []
        for key, (flag, kind) in NETWORK.items():
            if key in entry.network:
                out += _tokens(flag, kind, entry.network[key], self)
        where = self.certs(entry.host)
        if where is not None and not self.insecure:
            out += ["--certs", str(where)]
        return out + list(entry.args)

    # -- what each command takes from the file ------------------------------------
    def _named(self) -> list[str]:
        return [] if self.run is None else ["--run", self.run]

    def for_agent(self, robot_id: int) -> list[str]:
        return (
            self._named()
            + self.section_tokens("scenario", "algorithm", "swarm")
            + self.entry_tokens(self.robot(robot_id))
        )

    def _grace(self) -> list[str]:
        """``[swarm] grace``: how long the helpers wait for robots to come back."""
        grace = self.data.get("swarm", {}).get("grace")
        return [] if grace is None else ["--grace", _text(grace)]

    def for_field(self) -> list[str]:
        radius = self.data.get("algorithm", {}).get("params", {}).get("found_radius")
        extra = [] if radius is None else ["--found-radius", _text(radius)]
        tokens = self._named() + self.section_tokens("scenario") + extra + self._grace()
        return tokens + self.entry_tokens(self.field() or Entry(LOCAL_HOST))

    def for_recorder(self) -> list[str]:
        out = [] if self.out is None else ["--out", str(self.out / "run.mcap")]
        entry = self.recorder() or Entry(LOCAL_HOST)
        return self._named() + out + self._grace() + self.entry_tokens(entry)

    def for_router(self, name: str) -> list[str]:
        routers = self.routers()
        if name not in routers:
            known = ", ".join(routers) or "none"
            raise RunFileError(f"--config {self.path}: no [[router]] {name!r} (routers: {known})")
        return self._named() + self._grace() + self.entry_tokens(routers[name])

    def for_report(self) -> list[str]:
        """The recording at ``out`` (where the recorder wrote it) and ``out`` for the result."""
        if self.out is None:
            raise RunFileError(f"--config {self.path}: no out = DIR to find the recording in")
        return [str(self.out / "run.mcap"), "--out", str(self.out)]

    def for_echo(self) -> list[str]:
        """The run, live, through the recorder's network options (as a supervisor)."""
        entry = self.recorder() or Entry(LOCAL_HOST)
        entry = Entry(entry.host, entry.network)  # not the recorder's own arguments
        return self._named() + self.entry_tokens(entry)

    def for_sim(self) -> list[str]:
        return self.section_tokens("scenario", "algorithm")


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _tokens(flag: str, kind: str, value: Any, rf: RunFile) -> list[str]:
    if kind == "list":
        return [t for v in value for t in (flag, str(v))]
    if kind == "path":
        return [flag, str(rf.resolve(value))]
    return [flag, _text(value)]


# -- reading and checking ----------------------------------------------------------------
def load(path: str | Path) -> RunFile:
    """Read and check ``path``; RunFileError (one line) for anything off."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_BYTES + 1)
    except OSError as e:
        raise RunFileError(f"--config {path}: cannot read ({e.strerror or e})") from None
    if len(raw) > MAX_BYTES:
        raise RunFileError(f"--config {path}: larger than {MAX_BYTES >> 10} KiB")
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise RunFileError(f"--config {path}: not TOML: {' '.join(str(e).split())}") from None
    try:
        _check(data)
    except RunFileError as e:
        raise RunFileError(f"--config {path}: {e}") from None
    return RunFile(path, data)


def _check(data: dict[str, Any]) -> None:
    _known(data, TOP_KEYS | PROCESS_TABLES, "the file")
    for key in ("run", "out", "certs"):
        _string(data, key, key)
    if not isinstance(data.get("insecure", False), bool):
        raise RunFileError("insecure must be true or false")
    for name, flags in SECTIONS.items():
        table = _table(data, name, name)
        more = {"algorithm": {"params"}, "swarm": {"grace"}}.get(name, set())
        _known(table, set(flags) | more, f"[{name}]")
        for key, value in table.items():
            if key == "params":
                _params(value)
            elif not isinstance(value, (str, int, float)) or isinstance(value, bool):
                raise RunFileError(f"[{name}] {key} must be a string or a number")
    for name in ("field", "recorder", "robots"):
        _entry_table(_table(data, name, name), f"[{name}]")
    for table in ("robot", "ros2_robot"):
        ids: set[int] = set()
        for n, r in enumerate(_tables(data, table)):
            rid = r.get("id")
            if isinstance(rid, bool) or not isinstance(rid, int) or not 0 <= rid < 10_000:
                raise RunFileError(f"[[{table}]] number {n + 1}: id must be an integer 0..9999")
            if rid in ids:
                raise RunFileError(f"[[{table}]] id {rid} appears twice")
            ids.add(rid)
            _entry_table({k: v for k, v in r.items() if k != "id"}, f"[[{table}]] id {rid}")
    names: set[str] = set()
    for n, r in enumerate(_tables(data, "router")):
        name = r.get("name")
        if not isinstance(name, str) or not _safe(name, lower=True):
            raise RunFileError(
                f"[[router]] number {n + 1}: name must be 1-32 lower-case letters, digits or -"
            )
        if name in names:
            raise RunFileError(f"[[router]] {name} appears twice")
        names.add(name)
        _entry_table({k: v for k, v in r.items() if k != "name"}, f"[[router]] {name}")
    for host, table in _table(data, "hosts", "hosts").items():
        if not isinstance(table, dict) or not _safe(host):
            raise RunFileError(f"[hosts.{host}] must be a table named by a plain host name")
        _known(table, {"certs", "prefix"}, f"[hosts.{host}]")
        _string(table, "certs", f"[hosts.{host}] certs")
        prefix = table.get("prefix", [])
        if not isinstance(prefix, list) or not all(isinstance(x, str) and x for x in prefix):
            raise RunFileError(f"[hosts.{host}] prefix must be a list of strings")


def _safe(name: str, lower: bool = False) -> bool:
    """A host or router name: one path component, as in a bundle's folder name."""
    allowed = "abcdefghijklmnopqrstuvwxyz0123456789-" + (
        "" if lower else "ABCDEFGHIJKLMNOPQRSTUVWXYZ_."
    )
    return (
        0 < len(name) <= (32 if lower else 64) and name[0] not in ".-" and set(name) <= set(allowed)
    )


def _known(table: Mapping[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise RunFileError(
            f"{where}: unknown key {unknown[0]!r} (known: {', '.join(sorted(allowed))})"
        )


def _table(data: Mapping[str, Any], key: str, where: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise RunFileError(f"{where} must be a table ([{key}])")
    return value


def _tables(data: Mapping[str, Any], key: str) -> list[dict[str, Any]]:
    value = data.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise RunFileError(f"{key} must be an array of tables ([[{key}]])")
    return value


def _string(table: Mapping[str, Any], key: str, where: str) -> None:
    if key in table and (not isinstance(table[key], str) or not table[key]):
        raise RunFileError(f"{where} must be a non-empty string")


def _params(value: Any) -> None:
    if not isinstance(value, dict):
        raise RunFileError("[algorithm] params must be a table of NAME = VALUE")
    for k, v in value.items():
        if not isinstance(v, (str, int, float, bool)):
            raise RunFileError(f"[algorithm] params.{k} must be a string, number or boolean")


def _entry_table(table: Mapping[str, Any], where: str) -> None:
    _known(table, ENTRY_KEYS, where)
    for key in ("host", "mode", "zenoh_config"):
        _string(table, key, f"{where} {key}")
    if "host" in table and not _safe(table["host"]):
        raise RunFileError(f"{where} host must be a plain name (letters, digits, _ . -)")
    for key in ("listen", "connect", "args"):
        v = table.get(key, [])
        if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
            raise RunFileError(f"{where} {key} must be a list of strings")
