"""Makes paper3-zenoh.view.mcap, the small recording tests/test_dias/test_view_live.py replays.

    python tests/data/make_view_recording.py

It runs deploy/local.sh on paper3 trial 0 for 14 iterations (real processes over Zenoh),
and keeps only the viewer's channels of its recording (those with a schema), so the file
is about 160 KB instead of 700.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

HERE = Path(__file__).resolve().parent
OUT = HERE / "paper3-zenoh.view.mcap"


def viewer_channels_only(src: Path, dst: Path) -> int:
    """Copy the channels of ``src`` that have a schema to ``dst``; returns the messages."""
    n = 0
    with open(src, "rb") as f, open(dst, "wb") as g:
        w = Writer(g, compression=CompressionType.ZSTD)
        w.start(profile="", library="dias")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            if schema is None or channel.schema_id == 0:
                continue
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id]
                )
            w.add_message(
                channels[channel.id], message.log_time, message.data, message.publish_time
            )
            n += 1
        w.finish()
    return n


def main() -> None:
    root = HERE.parents[1]
    with tempfile.TemporaryDirectory() as out:
        cmd = ["bash", str(root / "deploy" / "local.sh"), "--set", "paper3", "--trial", "0"]
        env = {**os.environ, "DIAS_BIN": str(Path(sys.executable).parent)}
        subprocess.run([*cmd, "--max-iters", "14", "--out", out, "--quiet"], check=True, env=env)
        n = viewer_channels_only(Path(out) / "run.mcap", OUT)
    print(f"wrote {n} messages to {OUT} ({OUT.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
