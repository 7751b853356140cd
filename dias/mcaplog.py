"""Recording messages to MCAP files, and reading them back.

MCAP (https://mcap.dev) is the standard container for timestamped pub/sub messages, so a
recording opens in the ``mcap`` CLI or Foxglove as is.  Each Zenoh key gets one schema-less
channel: the MCAP registry lists ``msgpack`` and ``json`` as well-known message encodings, and
self-describing encodings need no schema record (schema id 0).  A channel may also name a
:class:`Schema` (the viewer's ``foxglove.*`` channels, dias.view), registered once per name.

Chunks are kept small and handed to the OS as soon as they are complete, so a process that
is killed hard loses at most the chunk in progress; ``mcap recover`` repairs such a file,
and :func:`read_mcap` can read one with ``on_truncated``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO

from mcap.exceptions import InvalidMagic
from mcap.records import Channel, Footer
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC, CompressionType, Writer

LIBRARY = "dias"
MSGPACK = "msgpack"
JSON = "json"

Record = tuple[str, bytes, int, str]
"""(topic, data, log_time_ns, message encoding) of one recorded message."""


@dataclass(frozen=True)
class Schema:
    """An MCAP schema record: its name, its encoding (e.g. ``protobuf``) and its definition."""

    name: str
    encoding: str
    data: bytes


class LogClock:
    """Wall-clock log times in ns that never decrease, so log-time order is the order things
    were seen even if the clock steps back."""

    def __init__(self) -> None:
        self._last = 0

    def __call__(self) -> int:
        self._last = max(time.time_ns(), self._last)
        return self._last


class McapError(ValueError):
    """A recording that cannot be read: missing, not MCAP, or corrupt (one-line message)."""


class McapLog:
    """An MCAP file being written; one channel per topic, registered on first use."""

    def __init__(self, path: str | os.PathLike[str], *, chunk_size: int = 64 * 1024) -> None:
        self.path = Path(path)
        self.counts: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._schemas: dict[Schema, int] = {}
        # never through a link planted at the path (ELOOP, an OSError the caller reports)
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644)
        self._file: IO[bytes] | None = os.fdopen(fd, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=LIBRARY)
        self._file.flush()

    @property
    def closed(self) -> bool:
        return self._file is None

    @property
    def total(self) -> int:
        """Messages written so far, over all topics."""
        return sum(self.counts.values())

    def write(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        encoding: str = MSGPACK,
        schema: Schema | None = None,
    ) -> None:
        """Append one message; a completed chunk goes to the OS at once (hard-kill safety).
        A topic keeps the schema of its first message."""
        if self._file is None:
            raise ValueError(f"{self.path}: recording is closed")
        channel = self._channels.get((topic, encoding))
        if channel is None:
            schema_id = 0
            if schema is not None:
                schema_id = self._schemas.get(schema, 0)
                if not schema_id:
                    schema_id = self._writer.register_schema(
                        schema.name, schema.encoding, schema.data
                    )
                    self._schemas[schema] = schema_id
            channel = self._writer.register_channel(topic, encoding, schema_id=schema_id)
            self._channels[(topic, encoding)] = channel
        self._writer.add_message(channel, log_time_ns, bytes(data), log_time_ns)
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self._file.flush()  # a no-op unless the writer just finished a chunk

    def flush(self) -> None:
        """Finish the chunk in progress and hand it to the OS (bounds loss on a hard kill)."""
        if self._file is not None:
            self._writer.flush()

    def close(self) -> None:
        """Write the summary and footer and close the file; calling it again does nothing."""
        if self._file is None:
            return
        file, self._file = self._file, None
        try:
            self._writer.finish()
        finally:
            file.close()

    def __enter__(self) -> McapLog:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def read_mcap(
    path: str | os.PathLike[str], *, on_truncated: Callable[[str], None] | None = None
) -> Iterator[Record]:
    """The messages of a recording as (topic, data, log_time_ns, encoding), in log-time order.

    The whole file is read before the first message is returned, so a bad file raises
    :class:`McapError` here rather than halfway through a caller's loop.  A file that ends
    before its footer (a recorder killed hard) raises too, unless ``on_truncated`` is given:
    it is then called with a one-line description and the complete chunks are returned.
    Messages with equal log times keep their file order.
    """
    out = list(stream_mcap(path, on_truncated=on_truncated))
    out.sort(key=lambda rec: rec[2])  # stable: ties keep file order
    return iter(out)


def stream_mcap(
    path: str | os.PathLike[str], *, on_truncated: Callable[[str], None] | None = None
) -> Iterator[Record]:
    """The messages of a recording in file order (a recorder's is log-time order), one at a
    time, so that memory does not grow with the file; :class:`McapError` (raised as the
    loop reaches the damage) and ``on_truncated`` as in :func:`read_mcap`."""
    p = Path(path)
    try:
        f = open(p, "rb")  # noqa: SIM115 (closed below)
    except FileNotFoundError:
        raise McapError(f"{p}: no such file") from None
    except OSError as e:
        raise McapError(f"{p}: cannot read ({e.strerror or e})") from None
    channels: dict[int, Channel] = {}
    count = 0
    footer = False
    with f:
        records = StreamReader(f, skip_magic=False).records
        while True:
            try:
                record = next(records, None)
            except Exception as e:  # corrupt input may make the reader raise anything
                _broken(p, e, count, on_truncated)
                return
            if record is None:
                break
            if isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, McapMessage):
                ch = channels.get(record.channel_id)
                if ch is None:
                    raise McapError(f"{p}: message on unknown channel {record.channel_id}")
                count += 1
                yield (ch.topic, record.data, record.log_time, ch.message_encoding)
            elif isinstance(record, Footer):
                footer = True
    if not footer:
        _broken(p, None, count, on_truncated)


def _broken(
    p: Path, e: BaseException | None, count: int, on_truncated: Callable[[str], None] | None
) -> None:
    """Raise McapError for an unreadable file, or report a truncated one and carry on."""
    if isinstance(e, InvalidMagic) or p.stat().st_size < len(MCAP0_MAGIC):
        raise McapError(f"{p}: not an MCAP file") from None
    what = f"{p}: truncated or corrupt after {count} messages"
    reason = "" if e is None else " ".join(str(e).split())
    if reason:
        what += f" ({type(e).__name__}: {reason})"
    if on_truncated is None:
        raise McapError(f"{what}; `mcap recover` can repair it") from None
    on_truncated(what)
