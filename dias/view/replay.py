"""``dias-view``: replay a recording's viewer channels to the live view, at a chosen speed.

It serves what ``dias-recorder`` and ``dias-sim --record`` wrote in Foxglove's schemas
(dias.view.draw), as recorded, bytes and log times unchanged, through the same server and
page as ``--view`` (dias.view.live): Foxglove connects to ``ws://HOST:PORT``, a browser
opens ``http://HOST:PORT/``.  It waits for a viewer to subscribe before it plays, so that
nothing is missed.

Exit status: 0 when the recording was played (with ``--exit``; without it, it serves
until Ctrl-C or SIGTERM), 2 for bad input (a missing or unreadable
file, not MCAP, no viewer channels, a taken port), 130 when interrupted.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path
from types import FrameType

from mcap.reader import make_reader

from dias.mcaplog import Schema
from dias.view.draw import Packet
from dias.view.live import SETTLE_S, LiveView, ViewError, add_view_access, open_view, view_address
from swarm.cliutil import OneLineParser, UsageError, add_config_argument, number, run_tool

PROG = "dias-view"
MAX_PAUSE_S = 2.0
"""The longest pause played between two messages, whatever the recording says."""


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description="Replay a recording (dias-recorder, dias-sim --record) to Foxglove or a "
        "browser: it serves the recording's viewer channels (foxglove.SceneUpdate, "
        "PosesInFrame, Grid, Log and the metrics) over the Foxglove WebSocket protocol and "
        "the page at http://HOST:PORT/, once a viewer has subscribed.",
    )
    p.add_argument("recording", type=Path, metavar="FILE.mcap", help="the recording")
    add_config_argument(p, "the recording (OUT/run.mcap)")
    p.add_argument(
        "--port",
        type=view_address,
        default=("127.0.0.1", 8765),
        metavar="[HOST:]PORT",
        help="where to serve (default 127.0.0.1:8765, Foxglove's usual port)",
    )
    p.add_argument(
        "--speed",
        type=number(0),
        default=1.0,
        metavar="X",
        help="X times as fast as recorded (default 1; 0: at once, and a slow viewer misses "
        "what overflows its queue)",
    )
    p.add_argument("--loop", action="store_true", help="play again from the start, until Ctrl-C")
    p.add_argument(
        "--exit",
        action="store_true",
        help="exit when played (default: keep serving, so a viewer keeps the last frame, "
        "until Ctrl-C)",
    )
    p.add_argument(
        "--no-wait", action="store_true", help="play at once, without waiting for a viewer"
    )
    add_view_access(p)
    p.add_argument("--quiet", action="store_true", help="no notes on stderr")
    return p


def load(path: Path) -> list[tuple[Packet, int]]:
    """The viewer's messages of ``path`` (the channels with a schema), in log-time order."""
    try:
        f = open(path, "rb")  # noqa: SIM115 (closed below)
    except OSError as e:
        raise UsageError(f"{path}: cannot read ({e.strerror or e})") from None
    out: list[tuple[Packet, int]] = []
    try:
        with f:
            schemas: dict[int, Schema] = {}
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                if schema is None or channel.schema_id == 0:
                    continue
                if schema.id not in schemas:
                    schemas[schema.id] = Schema(schema.name, schema.encoding, schema.data)
                packet = Packet(
                    channel.topic, channel.message_encoding, schemas[schema.id], message.data
                )
                out.append((packet, message.log_time))
    except Exception as e:  # a corrupt file may make the reader raise anything
        raise UsageError(f"{path}: not a readable MCAP file ({type(e).__name__})") from None
    if not out:
        raise UsageError(f"{path}: no viewer channels (recorded before dias had a viewer?)")
    return out


def play(view: LiveView, packets: list[tuple[Packet, int]], speed: float) -> None:
    """Send ``packets`` with their recorded spacing divided by ``speed`` (0: no spacing); a
    pause longer than :data:`MAX_PAUSE_S` (a recorder started long before the robots, or a
    file's odd log times) is played as that long."""
    due, last = time.monotonic(), packets[0][1]
    for packet, log_time in packets:
        if speed > 0:
            due += min(max(0, log_time - last) / 1e9 / speed, MAX_PAUSE_S)
            time.sleep(max(0.0, due - time.monotonic()))
        last = log_time
        view.sink(packet, log_time)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def replay(args: argparse.Namespace) -> str:
    packets = load(args.recording)
    note = (lambda _: None) if args.quiet else (lambda s: print(f"{PROG}: {s}", file=sys.stderr))
    view = open_view(args.port, args, PROG)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        for packet, _ in packets:  # every channel advertised before anyone connects
            view.declare(packet)
        if not args.no_wait:
            note(f"waiting for a viewer at {view.url} (Foxglove: {view.ws_url})")
            view.wait_for_viewer()
        span = (packets[-1][1] - packets[0][1]) / 1e9
        while True:
            note(f"playing {len(packets)} messages ({span:.1f} s recorded) at speed {args.speed:g}")
            play(view, packets, args.speed)
            if not args.loop:
                break
        time.sleep(SETTLE_S)  # the last messages still on their way to the viewer
        if not args.exit:
            note("played; serving the last frame until Ctrl-C")
            threading.Event().wait()
    finally:
        view.close()
    topics = len({p.topic for p, _ in packets})
    return f"replayed {len(packets)} messages on {topics} channels of {args.recording}"


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``dias-view``; returns the exit status."""
    return run_tool(
        PROG,
        build_parser(),
        argv,
        replay,
        bad_input=(ViewError,),
        config=lambda rf, _: rf.for_report()[:1],  # the recording in the file's out
    )


if __name__ == "__main__":
    raise SystemExit(main())
