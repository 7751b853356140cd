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

from swarm.runschema import NETWORK, SECTIONS, RunFileError, check

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

MAX_BYTES = 1 << 20
"""A run file is a page of settings; anything larger is refused before it is parsed."""

LOCAL_HOST = "local"
"""The host of a process whose entry names none."""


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
        entries += [self.ros2_robot(i) for i in self.ros2_robot_ids()]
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

    def for_bench(self) -> list[str]:
        """The file's policy (as --algorithms) and settings over a benchmark's trials."""
        return self._sweep("--algorithms", {"--max-iters", "--preset", "-p"})

    def for_study(self) -> list[str]:
        """The file's policy and settings for a study's sweep (a study takes no preset)."""
        if "preset" in self.data.get("algorithm", {}):
            raise RunFileError(f"--config {self.path}: dias-study takes no [algorithm] preset")
        return self._sweep("--policy", {"--max-iters", "-p"})

    def _sweep(self, policy_flag: str, keep: set[str]) -> list[str]:
        """For a sweep over trials, whose scenarios are its own: the policy, the found rule,
        stop and sync as -p, the seed, and of [algorithm]'s other flags those in ``keep``."""
        algo = self.data.get("algorithm", {})
        out = [] if "policy" not in algo else [policy_flag, _text(algo["policy"])]
        given = [k for k in ("found_rule", "stop", "sync") if k in algo]
        out += [t for k in given for t in ("-p", f"{k}={algo[k]}")]
        seed = self.data.get("scenario", {}).get("seed")
        out += [] if seed is None else ["--seed", _text(seed)]
        tokens = self.section_tokens("algorithm")
        pairs = [tokens[i : i + 2] for i in range(0, len(tokens), 2)]
        return out + [t for pair in pairs if pair[0] in keep for t in pair]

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
        check(data)
    except RunFileError as e:
        raise RunFileError(f"--config {path}: {e}") from None
    return RunFile(path, data)
