"""``dias-echo``: any dias message as one JSON line, live from a run or from a recording.

Live (``--run NAME --connect EP``), it subscribes to ``dias/<run>/**`` and prints each
message as it flies; a secure run admits it as the run's supervisor, given the run's
certificates (``--certs DIR``).  From a recording (``dias-echo FILE.mcap``) it prints the
raw msgpack channels in log-time order.  Either way a line is the message as a receiver
decodes it (``swarm.wire.codec``): ``{"key", "kind", "from", "t", "r", "to", "body"}``, float64
arrays as lists of numbers, other bytes as hex, a JSON ``info`` as JSON.  A payload that
does not decode is a line ``{"key", "error"}``, so nothing is hidden.  ``--robot``,
``--kind`` and ``--iteration`` keep only what matches.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import signal
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from dias.mcaplog import MSGPACK, McapError, read_mcap
from swarm.cliutil import OneLineParser, UsageError, add_config_argument, one_line, run_tool
from swarm.link.transport import TransportSetupError, TransportStats
from swarm.net import zsession
from swarm.wire import keys
from swarm.wire.codec import decode
from swarm.wire.messages import MAX_MESSAGE_BYTES, SCHEMAS, InvalidMessage, unpack_array

PROG = "dias-echo"


def _ints(text: str) -> frozenset[int]:
    """``2`` or ``0,2``: robot ids."""
    try:
        found = frozenset(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ids like 0,2, got {text!r}") from None
    if any(i < -1 for i in found):
        raise argparse.ArgumentTypeError(f"robot ids are >= 0 (the field is -1), got {text!r}")
    return found


def _span(text: str) -> tuple[int, float]:
    """``12`` or ``10-20`` (inclusive) or ``10-``: iterations."""
    lo, dash, hi = text.partition("-")
    try:
        first = int(lo)
        last = (math.inf if hi == "" else int(hi)) if dash else first
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T, A-B or A-, got {text!r}") from None
    if first < 0 or last < first:
        raise argparse.ArgumentTypeError(f"expected 0 <= A <= B, got {text!r}")
    return first, last


def _count(text: str) -> int:
    """--count: a whole number >= 1, checked when parsed."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return n


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description=__doc__.splitlines()[0].split(": ", 1)[1],
        epilog="examples:\n"
        "  dias-echo runs/zenoh-t0/run.mcap --kind state --robot 1\n"
        "  dias-echo --run demo --connect tcp/127.0.0.1:7447 --kind sources\n"
        "  dias-echo --run local-4242 --connect tls/127.0.0.1:41231 --certs runs/local-4242/certs",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("recording", nargs="?", type=Path, help="an MCAP file (else: live)")
    zsession.add_zenoh_arguments(p, default_run="", title="live")
    add_config_argument(p, "the run and its network (the recorder's) for a live run")
    f = p.add_argument_group("filters")
    f.add_argument("--robot", type=_ints, metavar="ID[,ID]", help="only from these robots")
    f.add_argument("--kind", metavar="K[,K]", help="only these kinds, e.g. state,sources")
    f.add_argument(
        "--iteration",
        type=_span,
        metavar="T|A-B",
        help="only messages whose t is T (or A..B); t is the wire's index, counted from 0, "
        "so iteration k of result.json has t = k - 1",
    )
    f.add_argument("--count", type=_count, metavar="N", help="stop after N lines")
    return p


def _jsonable(kind: str, body: Any) -> Any:
    """A decoded body as JSON: float64 arrays as lists, other bytes as hex."""
    schema = SCHEMAS.get(kind, {})
    out = {}
    for name, value in body.items():
        if isinstance(value, bytes | bytearray | memoryview):
            spec = schema.get(name)
            if spec is not None and spec.type == "f64bytes":
                value = unpack_array(bytes(value)).tolist()
            elif name == "info":
                value = json.loads(bytes(value))
            else:
                value = bytes(value).hex()
        elif isinstance(value, dict):
            value = _jsonable("", value)
        out[name] = value
    return out


def line(key: str, data: bytes) -> dict[str, Any]:
    """One message as it is printed."""
    try:
        m = decode(data)
        body = _jsonable(m.kind, m.body)
    except (InvalidMessage, ValueError) as e:
        return {"key": key, "error": one_line(e)}
    return {"key": key, "kind": m.kind, "from": m.sender, "t": m.t, "r": m.r, "to": m.to,
            "body": body}  # fmt: skip


def keeper(args: argparse.Namespace) -> Callable[[dict[str, Any]], bool]:
    """Whether a printed line passes the filters."""
    kinds = None if not args.kind else frozenset(args.kind.split(","))

    def keep(row: dict[str, Any]) -> bool:
        if "error" in row:
            return kinds is None and args.robot is None and args.iteration is None
        if kinds is not None and row["kind"] not in kinds:
            return False
        if args.robot is not None and row["from"] not in args.robot:
            return False
        return args.iteration is None or args.iteration[0] <= row["t"] <= args.iteration[1]

    return keep


def from_recording(path: Path) -> Iterable[dict[str, Any]]:
    for topic, data, _, encoding in read_mcap(path, on_truncated=lambda _: None):
        if encoding == MSGPACK:
            yield line(topic, data)


async def live(args: argparse.Namespace, emit: Callable[[dict[str, Any]], bool]) -> None:
    """Print what the run's session delivers until Ctrl-C, SIGTERM or --count."""
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    session = zsession.open_session(zsession.config_from_args(args, "supervisor"))

    def handle(key: str, data: bytes) -> None:
        if not emit(line(key, data)):
            stop.set()

    # bounded as the recorder's: a flood costs at most MAX_PENDING_BYTES waiting
    dropped = TransportStats()
    intake = zsession.Intake(loop, handle, dropped)
    try:
        session.declare_subscriber(
            f"{keys.prefix(args.run)}/**", intake.callback(MAX_MESSAGE_BYTES)
        )
        await stop.wait()
    finally:
        session.close()
    if dropped.oversized or dropped.overflow:
        print(
            f"{PROG}: dropped {dropped.oversized + dropped.overflow} messages unread "
            "(too large, or too many at once)",
            file=sys.stderr,
        )


def echo(args: argparse.Namespace) -> int:
    if (args.recording is None) == (not args.run):
        raise UsageError("give a recording, or --run NAME (and --connect) to watch live")
    keep, left = keeper(args), [math.inf if args.count is None else args.count]

    def emit(row: dict[str, Any]) -> bool:
        """Print ``row`` if it passes; False once --count lines are out."""
        if left[0] > 0 and keep(row):
            print(json.dumps(row), flush=True)
            left[0] -= 1
        return left[0] > 0

    if args.recording is not None:
        for row in from_recording(args.recording):
            if not emit(row):
                break
        return 0
    zsession.warn_if_insecure(args, PROG)
    asyncio.run(live(args, emit))
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        bad = (McapError, TransportSetupError)
        return run_tool(
            PROG, build_parser(), argv, echo, bad_input=bad, config=lambda rf, _: rf.for_echo()
        )
    except BrokenPipeError:  # | head: the reader has what it wanted
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
