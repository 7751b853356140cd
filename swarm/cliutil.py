"""What every dias command-line tool shares: one-line errors."""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any, NoReturn

from swarm import runfile, runschema


class UsageError(Exception):
    """Bad input from the command line; the message is the one line printed (exit 2)."""


class RunFailed(RuntimeError):
    """The run could not go on; the message is the one line printed (exit 1)."""


def one_line(e: BaseException) -> str:
    """An exception's message on one line (its type's name if it has none)."""
    return " ".join(str(e).split()) or type(e).__name__


def version() -> str:
    """The installed dias's version (``unknown`` when run from a tree never installed)."""
    try:
        return metadata.version("dias")
    except metadata.PackageNotFoundError:
        return "unknown"


class OneLineParser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line, like every other error of the tools;
    one with ``--help`` also has ``--version``."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if self.add_help:
            self.add_argument("--version", action="version", version=f"%(prog)s {version()}")

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def format_help(self) -> str:
        """The help; an ``epilog`` given as a function is made only now, for a --help that
        lists what takes long to gather (every policy's parameters: 1-2 s of imports and
        construction that no ordinary run should pay)."""
        if callable(self.epilog):
            self.epilog = self.epilog()
        return super().format_help()


def number(low: float, high: float = math.inf, *, above: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number from ``low`` (exclusive with ``above``) to ``high``,
    so that a bad value is a one-line usage error when the command line is parsed."""
    at_least = f"> {low:g}" if above else f">= {low:g}"
    wanted = at_least if high == math.inf else f"{at_least} and <= {high:g}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        in_range = (value > low if above else value >= low) and value <= high
        if not (math.isfinite(value) and in_range):
            raise argparse.ArgumentTypeError(f"must be a finite number {wanted}, got {text}")
        return value

    return parse


def run_tool(
    prog: str,
    parser: argparse.ArgumentParser,
    argv: list[str] | None,
    body: Callable[[argparse.Namespace], int | str],
    *,
    bad_input: tuple[type[BaseException], ...] = (),
    failures: tuple[type[BaseException], ...] = (),
    config: Callable[[Any, list[str]], list[str]] | None = None,
) -> int:
    """Parse, run ``body`` and map what it raises onto the tools' exit statuses.

    ``body`` returns an exit status, or a summary line to print (status 0).  With
    ``config`` (what a command takes from a run file: ``RunFile.for_agent`` and the like),
    ``--config FILE`` is expanded first (swarm.runfile.expand).
    Bad input (``UsageError`` and ``bad_input``) is status 2, a failed run
    (``RunFailed`` and ``failures``) 1, Ctrl-C 130; each with one line on stderr, no
    traceback.
    """
    try:
        if config is not None:
            try:
                argv = expand(sys.argv[1:] if argv is None else argv, config)
            except runfile.RunFileError as e:
                print(f"{prog}: error: {e}", file=sys.stderr)
                return 2
        try:
            args = parser.parse_args(argv)
        except SystemExit as e:  # --help (0) or a usage error (2)
            return e.code if isinstance(e.code, int) else 2
        try:
            out = body(args)
        except (UsageError, *bad_input) as e:
            print(f"{prog}: error: {e}", file=sys.stderr)
            return 2
        except (RunFailed, *failures) as e:
            print(f"{prog}: error: {e}", file=sys.stderr)
            return 1
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    if isinstance(out, str):
        print(out)
        return 0
    return out


def add_config_argument(p: argparse.ArgumentParser, what: str) -> None:
    """--config FILE, for --help (run_tool's ``config`` reads it before parsing)."""
    p.add_argument(
        "--config",
        metavar="FILE",
        help=f"a run file (TOML, docs/runtime.md): {what} come from it; any option given "
        "on the command line overrides the file's",
    )


PROJECT_FILES = ("pyproject.toml", "setup.py", "setup.cfg", "__init__.py")


def runs_dir() -> Path:
    """Where outputs go without ``--out``: ``./runs``, unless the current directory is a
    Python project or package (one of PROJECT_FILES in it), whose next ``pip install``
    would take a ``runs/`` folder for a package: then the user's data folder,
    ``$XDG_DATA_HOME/dias/runs`` (default ``~/.local/share/dias/runs``)."""
    here = Path.cwd()
    if not any((here / name).exists() for name in PROJECT_FILES):
        return Path("runs")
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "dias" / "runs"


def make_out_dir(path: Path, option: str = "--out") -> Path:
    """Create an output directory now, so that a bad one fails before any work."""
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option} {path} exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"{option} {path}: cannot create ({e.strerror or e})") from None
    return path


def write_new(path: Path, data: bytes, mode: int = 0o644) -> None:
    """``data`` as a new file of ``mode`` at ``path``: made with O_EXCL and O_NOFOLLOW beside
    it, then renamed over it, so neither a link planted at ``path`` (the rename replaces it,
    never follows it) nor an older file's looser mode is ever used."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.new")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, mode)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


# -- --config: a run file's options before the user's (swarm.runfile) ------------------
def merge(file_tokens: Sequence[str], argv: Sequence[str]) -> list[str]:
    """The file's tokens, less those of every flag ``argv`` gives (and of its choice group,
    runschema.EXCLUSIVE), then ``argv``: a flag given overrides the file.  ``-p`` adds to the
    file's instead: assignments apply in order, so the user's come last and win."""
    given = {
        runschema.ALIASES.get(t.split("=", 1)[0], t.split("=", 1)[0])
        for t in argv
        if t.startswith("-")
    }
    for group in runschema.EXCLUSIVE:
        if given & group - {"--trial"}:
            given |= group
    given.discard("--param")
    out: list[str] = []
    i = 0
    while i < len(file_tokens):
        flag = runschema.ALIASES.get(file_tokens[i], file_tokens[i])
        has_value = i + 1 < len(file_tokens) and not file_tokens[i + 1].startswith("--")
        width = 2 if has_value else 1
        if flag not in given:
            out += file_tokens[i : i + width]
        i += width
    return out + list(argv)


def expand(argv: Sequence[str], tokens) -> list[str]:
    """``argv`` with its ``--config FILE`` replaced by what ``tokens(run_file, argv)`` takes
    from the file (:func:`merge`: flags given win); ``argv`` as it is without --config."""
    path = config_path(argv)
    if path is None:
        return list(argv)
    rest = strip_config(argv)
    return merge(tokens(runfile.load(path), rest), rest)


def config_path(argv: Sequence[str]) -> str | None:
    """The value of ``--config`` in ``argv`` (``--config F`` or ``--config=F``), or None."""
    if argv and argv[-1] == "--config":
        raise runfile.RunFileError("--config needs a file")
    return option_value(argv, "--config")


def strip_config(argv: Sequence[str]) -> list[str]:
    out: list[str] = []
    skip = False
    for t in argv:
        if skip:
            skip = False
        elif t == "--config":
            skip = True
        elif not t.startswith("--config="):
            out.append(t)
    return out


def option_value(argv: Sequence[str], flag: str) -> str | None:
    """The last value of ``flag`` in ``argv`` (before a command is parsed: --id, --name)."""
    value = None
    for i, t in enumerate(argv):
        if t == flag and i + 1 < len(argv):
            value = argv[i + 1]
        elif t.startswith(flag + "="):
            value = t.split("=", 1)[1]
    return value
