"""``OUT/trials.jsonl``: one JSON line per finished trial, appended as each one ends, so
that a crash or Ctrl-C loses only the trials still running."""

from __future__ import annotations

import json
import os
from pathlib import Path

from dias.bench.tasks import canonical

TRIALS_FILE = "trials.jsonl"


def read_records(path: Path) -> tuple[dict[str, dict], int]:
    """The finished trials by key (first line wins) and the number of unreadable lines,
    e.g. the half-written last line of a crashed run."""
    records: dict[str, dict] = {}
    bad = 0
    if not path.exists():
        return records, bad
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            key = canonical(rec["key"])
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            bad += 1
            continue
        records.setdefault(key, rec)
    return records, bad


def open_records(path: Path):
    """The record file for appending; a half-written last line is closed off first, so that
    the next record starts on a line of its own (the broken line stays unreadable, ignored)."""
    if path.exists() and path.stat().st_size > 0:
        with path.open("rb") as f:
            f.seek(-1, os.SEEK_END)
            ends_clean = f.read(1) == b"\n"
        if not ends_clean:
            with path.open("ab") as f:
                f.write(b"\n")
    return path.open("a", encoding="utf-8")
