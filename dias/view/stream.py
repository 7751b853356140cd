"""The viewer's stream: a run's messages in, Foxglove messages out to every sink.

A :class:`Stream` feeds each message to a :class:`~dias.view.scene.Scene`, draws what it
completes (dias.view.draw) and hands each packet to its sinks: the recording
(:func:`recording_sink`) and the live server (dias.view.live).  The recorders of both bodies
use it, so ``dias-recorder`` and ``dias-sim --record`` write the same channels.
"""

from __future__ import annotations

from collections.abc import Callable

from dias.mcaplog import McapLog
from dias.view.draw import Packet, event_packet, finished_packet, frame_packets
from dias.view.scene import Event, Frame, Scene
from swarm.wire.codec import decode
from swarm.wire.messages import InvalidMessage, Message

Sink = Callable[[Packet, int], None]
"""Takes one packet and its log time (ns)."""
Observer = Callable[[Scene, list[Frame], list[Event]], None]
"""Sees the frames and events each message completed (dias.progress.SceneProgress)."""


def recording_sink(log: McapLog) -> Sink:
    """Writes each packet to ``log`` on its own channel, with its schema."""
    return lambda p, ns: log.write(p.topic, p.data, ns, p.encoding, p.schema)


class Stream:
    """Scene, drawing and sinks of one run (``clock`` stamps what it sends, in ns)."""

    def __init__(
        self,
        run: str,
        sinks: list[Sink],
        clock: Callable[[], int],
        observers: list[Observer] | None = None,
    ) -> None:
        self.scene = Scene(run)
        self.sinks = sinks
        self.clock = clock
        self.observers = observers or []
        self.frames = 0

    def message(self, key: str, msg: Message) -> None:
        """A decoded message heard on ``key``."""
        self._send(*self.scene.feed(key, msg))

    def put(self, key: str, data: bytes) -> None:
        """A message as heard from the network; only the kinds a scene reads are decoded."""
        if not self.scene.wants(key):
            return
        try:
            msg = decode(data)
        except InvalidMessage:
            self.scene.dropped += 1
            return
        self.message(key, msg)

    def close(self) -> None:
        """Send the frames still waiting for robots, then that the run is over."""
        self._send(*self.scene.close())
        if self.scene.setting is not None:
            ns = self.clock()
            for sink in self.sinks:
                sink(finished_packet(self.scene.iterations), ns)

    def _send(self, frames: list[Frame], events: list[Event]) -> None:
        if not (frames or events):
            return
        for observe in self.observers:
            observe(self.scene, frames, events)
        ns = self.clock()
        packets = [event_packet(e, ns) for e in events]
        setting = self.scene.setting
        for f in frames:
            packets.extend(frame_packets(setting, f, ns))
        self.frames += len(frames)
        for sink in self.sinks:
            for p in packets:
                sink(p, ns)
