"""The run file's keys (swarm.runfile): which tables and keys there are, the flags they
stand for, and the checks a file passes when it is read, before any command sees it
(values are checked again as the command's own flags)."""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

HOST_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}")
"""A host's name: one path component (its bundle is a folder, certs/hosts/<host>)."""
ROUTER_NAME = re.compile(r"[a-z0-9][a-z0-9-]{0,31}")
"""A router's name, the <name> of its identity router-<name> (swarm.net.pki)."""

# table -> key -> (flag, kind); kind: "value", "list" (a flag per item), "path" (relative
# to the file)
SECTIONS: dict[str, dict[str, tuple[str, str]]] = {
    "scenario": {
        "set": ("--set", "value"),
        "trial": ("--trial", "value"),
        "file": ("--scenario", "path"),
        "random_sources": ("--random-sources", "value"),
        "map_size": ("--map-size", "value"),
        "start_radius": ("--start-radius", "value"),
        "robots": ("--robots", "value"),
        "seed": ("--seed", "value"),
    },
    "algorithm": {
        "policy": ("--policy", "value"),
        "max_iters": ("--max-iters", "value"),
        "preset": ("--preset", "value"),
        "found_rule": ("--found-rule", "value"),
        "stop": ("--stop", "value"),
        "sync": ("--sync", "value"),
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


def check(data: dict[str, Any]) -> None:
    """RunFileError (one line) for a key, table or type the format does not have."""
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
        if not isinstance(name, str) or not ROUTER_NAME.fullmatch(name):
            raise RunFileError(
                f"[[router]] number {n + 1}: name must be 1-32 lower-case letters, digits or -"
            )
        if name in names:
            raise RunFileError(f"[[router]] {name} appears twice")
        names.add(name)
        _entry_table({k: v for k, v in r.items() if k != "name"}, f"[[router]] {name}")
    for host, table in _table(data, "hosts", "hosts").items():
        if not isinstance(table, dict) or not HOST_NAME.fullmatch(host):
            raise RunFileError(f"[hosts.{host}] must be a table named by a plain host name")
        _known(table, {"certs", "prefix"}, f"[hosts.{host}]")
        _string(table, "certs", f"[hosts.{host}] certs")
        prefix = table.get("prefix", [])
        if not isinstance(prefix, list) or not all(isinstance(x, str) and x for x in prefix):
            raise RunFileError(f"[hosts.{host}] prefix must be a list of strings")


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
    if "host" in table and not HOST_NAME.fullmatch(table["host"]):
        raise RunFileError(f"{where} host must be a plain name (letters, digits, _ . -)")
    for key in ("listen", "connect", "args"):
        v = table.get(key, [])
        if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
            raise RunFileError(f"{where} {key} must be a list of strings")
