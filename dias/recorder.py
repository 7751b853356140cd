"""``dias-recorder``: record every message of a Zenoh run to an MCAP file.

It subscribes to ``dias/<run>/**`` and to the run's liveliness tokens, and writes each put
as it arrives (topic: the key, data: the msgpack payload, log time: the receive time) and
each token change as a small JSON message on the token's key.  ``dias-report`` scores the
file afterwards.  Beside these raw channels it writes the viewer's channels in Foxglove's
schemas (dias.view.stream), so Foxglove shows the run, and with ``--view PORT`` it serves
them live (dias.view.live).

Zenoh's callbacks only copy the bytes and hand them to the event loop (swarm.net.zsession); the
file is written from the loop.  On SIGINT or SIGTERM (a background job of a script ignores
SIGINT, so SIGTERM is the one that matters) the session is closed first, what it delivered
until then is written, and the file is finished, so nothing received is lost.

Exit status: 0 when the recording was finished (also after a signal), 1 when writing failed,
2 for bad input; every error is one line on stderr.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
import threading
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path

import zenoh

from dias.mcaplog import JSON, MSGPACK, LogClock, McapLog
from dias.progress import SceneProgress
from dias.view import ros2 as ros2_view
from dias.view.live import ViewError, add_view_argument, open_view
from dias.view.stream import Observer, Sink, Stream, recording_sink
from swarm.cliutil import OneLineParser, UsageError, add_config_argument, number, run_tool
from swarm.link.transport import TransportStats
from swarm.net import pki, zsession
from swarm.net.lifetime import RunEnd, add_lifetime_arguments
from swarm.wire import keys
from swarm.wire.messages import MAX_MESSAGE_BYTES, RUN

PROG = "dias-recorder"
FLUSH_S = 1.0
"""Finish the chunk in progress at least this often, so a hard kill loses at most ~1 s."""
ALIVE = b'{"alive": true}'
GONE = b'{"alive": false}'
MAX_CHANNELS = 60_000
"""Topics one recording keeps (MCAP numbers channels with 16 bits; the viewer's are a few)."""
MAX_SENDER_CHANNELS = 1_024
"""Addressed topics (``consensus/<to>``) of one sender, for up to 512
robots, besides its few others
(100 000 puts on distinct keys under one robot's prefix overflowed MCAP's channel ids)."""
MAX_SENDER_EVENTS = 32
"""``run`` events (start, finish) of one sender that are written even past its byte
share, so that a robot that flooded is still seen to start and finish."""
MAX_KIND_MB = 64
"""Bytes of one kind of message from one sender (an honest robot's largest, its estimates,
take about 9 MB per 1 000 iterations on the paper's grid).  Per kind, so that a flood of
one kind leaves its sender's declarations and states recorded: with one budget per sender,
robot 1's 4 MiB estimates once took its sources out of the record, and a source the swarm
had found was scored as missed."""
MAX_TOTAL_MB = 2048


class Admission:
    """What the recorder writes: only the run's topics (:func:`swarm.wire.keys.is_topic`)
    and liveliness keys; from any one sender at most :data:`MAX_SENDER_CHANNELS`
    addressed topics and ``kind_bytes`` bytes of each kind of message (its start and
    finish always), and :data:`MAX_CHANNELS` topics and ``total_bytes`` in all, so that
    no sender's traffic can kill it or fill the disk (400 puts of 4 MiB made a 1.68 GB file
    in 24 s), nor crowd the others out.  Called on Zenoh's threads; what it refuses is
    counted by reason."""

    def __init__(self, run: str, kind_bytes: int, total_bytes: int) -> None:
        self.run = run
        self.kind_bytes = kind_bytes
        self.total_bytes = total_bytes
        self.refused: Counter[str] = Counter()
        self.total = 0
        self._bytes: Counter[str] = Counter()
        self._events: Counter[str] = Counter()
        self._addressed: Counter[str] = Counter()  # addressed topics, per sender
        self.topics = 0
        self._topics: dict[str, set[str]] = {}
        self._lock = threading.Lock()

    def admit(self, key: str, size: int, *, alive: bool = False) -> bool:
        with self._lock:
            shaped = keys.parse_alive(key) is not None if alive else keys.is_topic(self.run, key)
            sender = ("alive" if alive else key.split("/")[3]) if shaped else ""
            budget = "alive" if alive else "/".join(key.split("/")[2:5])  # robot/<id>/<kind>
            event = key.endswith(f"/{RUN}") and self._events[sender] < MAX_SENDER_EVENTS
            why = (
                self._refusal(key, size, sender, budget, event)
                if shaped
                else "not a key of the run"
            )
            if why is not None:
                self.refused[why] += 1
                return False
            topics = self._topics.setdefault(sender, set())
            if key not in topics:
                topics.add(key)
                self.topics += 1
                self._addressed[sender] += _addressed(key)
            if event:  # a start or finish: always, up to a few
                self._events[sender] += 1
            else:
                self._bytes[budget] += size
                self.total += size
            return True

    def _refusal(self, key: str, size: int, sender: str, budget: str, event: bool) -> str | None:
        if key not in self._topics.get(sender, ()):
            if _addressed(key) and self._addressed[sender] >= MAX_SENDER_CHANNELS:
                return f"over {MAX_SENDER_CHANNELS} topics from one sender"
            if self.topics >= MAX_CHANNELS:
                return f"over {MAX_CHANNELS} topics"
        if event:
            return None
        if self._bytes[budget] + size > self.kind_bytes:
            return f"over {self.kind_bytes // 2**20} MB of one kind from one sender"
        if self.total + size > self.total_bytes:
            return f"over {self.total_bytes // 2**20} MB in all"
        return None


def _addressed(key: str) -> bool:
    """``dias/<run>/robot/<id>/<kind>/<to>``: one topic per recipient (a run's topic or
    liveliness key, so never another with 5 slashes)."""
    return key.count("/") == 5


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description="Record every message of a Zenoh run (dias/<run>/**) and its liveliness "
        "tokens to an MCAP file, until the robots are gone (--grace) or SIGINT/SIGTERM. "
        "Prints one summary line on stdout.",
    )
    add_config_argument(p, "the run, the output and the recorder's network options")
    zsession.add_zenoh_arguments(p)
    p.add_argument(
        "--out", type=Path, metavar="FILE", help="the MCAP file to write (default <run>.mcap)"
    )
    add_lifetime_arguments(p, "finish the file and exit")
    p.add_argument(
        "--quiet",
        action="store_true",
        help="no notes on stderr (without it, a 'recording ...' line says when it is subscribed)",
    )
    p.add_argument(
        "--progress",
        choices=("auto", "bar", "lines"),
        nargs="?",
        const="auto",
        help="on stdout, a progress bar of the iterations and sources found (bar; auto: on a "
        "terminal only) and a line when the swarm has formed, a robot is lost or rejoins, "
        "and the run is done",
    )
    p.add_argument(
        "--max-mb",
        type=number(1, 2**30),
        default=MAX_TOTAL_MB,
        metavar="MB",
        help="record at most MB megabytes of messages in all; later ones are counted, not "
        f"written (default {MAX_TOTAL_MB})",
    )
    p.add_argument(
        "--max-kind-mb",
        type=number(1, 2**30),
        default=MAX_KIND_MB,
        metavar="MB",
        help="at most MB megabytes of each kind of message (state, estimate, ...) from any "
        "one robot (or the field), so that one faulty or hostile sender cannot crowd out the "
        f"rest, nor its flood of one kind its other kinds (default {MAX_KIND_MB}); at most "
        f"{MAX_CHANNELS} topics, and only the run's keys, are recorded",
    )
    add_view_argument(p)
    ros2_view.add_arguments(p)
    return p


class Recorder:
    """Writes what the session delivers; runs on the event loop only."""

    def __init__(
        self,
        log: McapLog,
        stop: asyncio.Event,
        run: str,
        admission: Admission,
        *,
        sinks: Sequence[Sink] = (),
        observers: Sequence[Observer] = (),
        end: RunEnd | None = None,
        note: Callable[[str], None] = lambda _: None,
    ) -> None:
        self.log = log
        self.stop = stop
        self.end = end or RunEnd(stop, 0.0, stay=True)
        self.note = note
        self.error: OSError | None = None
        self.dropped = TransportStats()  # what a flood made it drop unread
        self.clock = LogClock()
        self.admission = admission
        self.stream = Stream(run, [recording_sink(log), *sinks], self.clock, list(observers))

    def _guarded(self, write: Callable[[], None]) -> None:
        if self.log.closed or self.error is not None:
            return
        try:
            write()
        except OSError as e:
            self.error = e
            self.stop.set()

    def on_put(self, key: str, data: bytes) -> None:
        """A put the Intake admitted (:class:`Admission`, on Zenoh's thread)."""
        self._guarded(lambda: self.log.write(key, data, self.clock(), MSGPACK))
        self._guarded(lambda: self.stream.put(key, data))

    def finish(self) -> None:
        """Draw what the run left waiting, then close the file."""
        self._guarded(self.stream.close)
        self.log.close()

    def on_alive(self, key: str, alive: bool) -> None:
        if not self.admission.admit(key, len(ALIVE), alive=True):
            return
        self._guarded(lambda: self.log.write(key, ALIVE if alive else GONE, self.clock(), JSON))
        who = keys.parse_alive(key)
        name = f"robot {who}" if isinstance(who, int) else who or key
        self.note(f"{name} {'up' if alive else 'gone'}")
        if isinstance(who, int):
            self.end.robot(who, alive)


def _check(args: argparse.Namespace) -> Path:
    """Range checks and the output path; raises UsageError."""
    try:
        keys.check_run_name(args.run)
    except ValueError as e:
        raise UsageError(f"--run: {e}") from None
    out: Path = args.out if args.out is not None else Path(f"{args.run}.mcap")
    if out.is_dir():
        raise UsageError(f"--out {out} is a directory")
    return out


async def record(
    args: argparse.Namespace, out: Path, cfg: zenoh.Config
) -> tuple[McapLog, TransportStats, Counter[str], int]:
    """Record until stopped; returns the (closed) log, what was dropped unread, what was
    refused (by reason) and the exit status."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        log = McapLog(out)
    except OSError as e:
        raise UsageError(f"--out {out}: cannot write ({e.strerror or e})") from None
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):  # installed first: a signal always finishes
        loop.add_signal_handler(sig, stop.set)
    view = ros = None
    try:
        view = None if args.view is None else open_view(args.view, args, PROG)
        ros = ros2_view.open_ros_view(args)
        session = await asyncio.to_thread(zsession.open_session, cfg)
    except (zsession.ZenohSetupError, ViewError):
        for opened in (view, ros):  # a session left open would hang the exit
            if opened is not None:
                opened.close()
        log.close()
        out.unlink(missing_ok=True)
        raise
    note = (lambda _: None) if args.quiet else (lambda s: print(f"{PROG}: {s}", file=sys.stderr))
    zsession.warn_if_insecure(args, pki.SUPERVISOR_IDENTITY)
    progress = None
    if args.progress is not None:
        bar = None if args.progress == "auto" else args.progress == "bar"
        progress = SceneProgress(PROG, file=sys.stdout, bar=bar)
    admission = Admission(args.run, int(args.max_kind_mb * 2**20), int(args.max_mb * 2**20))
    rec = Recorder(
        log,
        stop,
        args.run,
        admission,
        sinks=[] if view is None else [view.sink],
        observers=[o for o in (progress, ros) if o is not None],
        end=RunEnd(stop, args.grace, args.stay),
        note=note,
    )
    if view is not None:
        wait = "" if args.no_wait else "; waiting for a viewer (--no-wait: start at once)"
        note(f"live view at {view.url} (Foxglove: {view.ws_url}){wait}")
    try:
        intake = zsession.Intake(
            loop,
            rec.on_put,
            rec.dropped,
            sender_of=lambda key: keys.sender_of(args.run, key, 2**20),
            admit=admission.admit,
        )
        session.declare_subscriber(keys.everything(args.run), intake.callback(MAX_MESSAGE_BYTES))
        session.liveliness().declare_subscriber(
            f"{keys.prefix(args.run)}/alive/**",
            zsession.alive_to_loop(loop, rec.on_alive),
            history=True,
        )
        if view is not None and not args.no_wait:
            await asyncio.to_thread(view.wait_for_viewer, stop)
        note(f"recording {keys.everything(args.run)} to {out} (stop with Ctrl-C or SIGTERM)")
        while not stop.is_set():
            try:
                await asyncio.wait_for(stop.wait(), FLUSH_S)
            except asyncio.TimeoutError:
                try:
                    log.flush()
                except OSError as e:
                    rec.error = e
                    break
    finally:
        await zsession.close_session(session)
        for _ in range(3):  # run what Zenoh handed to the loop before it closed
            await asyncio.sleep(0)
        try:
            rec.finish()
        except OSError as e:
            rec.error = rec.error or e
        if progress is not None:
            progress.close()
        if view is not None:
            view.close()
        if ros is not None:
            await asyncio.to_thread(ros.close)
    if rec.error is not None:
        print(f"{PROG}: error: writing {out}: {rec.error.strerror or rec.error}", file=sys.stderr)
        return log, rec.dropped, admission.refused, 1
    return log, rec.dropped, admission.refused, 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``dias-recorder``; returns the exit status."""

    def body(args: argparse.Namespace) -> int:
        out = _check(args)
        cfg = zsession.config_from_args(args, pki.SUPERVISOR_IDENTITY)
        log, lost, refused, status = asyncio.run(record(args, out, cfg))
        topics = len(log.counts)
        dropped = lost.oversized + lost.overflow
        print(
            f"recorded {log.total} message{'s' if log.total != 1 else ''} on {topics} "
            f"topic{'s' if topics != 1 else ''} to {out}"
            + (f" (dropped {dropped} unread: too large or too many at once)" if dropped else "")
            + "".join(f"; refused {n}: {why}" for why, n in sorted(refused.items()))
        )
        return status

    return run_tool(
        PROG,
        build_parser(),
        argv,
        body,
        bad_input=(zsession.ZenohSetupError, ViewError),
        config=lambda rf, _argv: rf.for_recorder(),
    )


if __name__ == "__main__":
    raise SystemExit(main())
