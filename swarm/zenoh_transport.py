"""The network body: one robot's Transport over a Zenoh session.

Same interface and same receive path (:class:`swarm.endpoint.Endpoint`) as
the memory bus; what differs is only how bytes travel:

* publishes are Zenoh puts on ``swarm.keys.topic`` with congestion control
  BLOCK (nothing is dropped silently by a full queue) and ``express`` (sent at
  once, not batched: the swarm runs in lockstep);
* the robot subscribes to the kinds it consumes, samples only when addressed
  to it; Zenoh's callback threads hand the bytes to the event loop;
* peers are known from liveliness tokens, not from a list; a vanished token
  wakes every pending collect, so nobody waits for a dead robot;
* field requests are Zenoh queries to the field's queryables, completed from
  Zenoh's reply callbacks into an asyncio future.
"""

from __future__ import annotations

import asyncio
import contextlib

import zenoh

from swarm import keys
from swarm.codec import encode
from swarm.endpoint import Endpoint
from swarm.geometry import Bounds
from swarm.loss import LossModel
from swarm.messages import (
    CONSENSUS,
    REPLY_OF,
    REQUEST_KINDS,
    SAMPLES,
    SOURCES,
    STATE,
    Message,
)
from swarm.zsession import to_loop

ENCODING = zenoh.Encoding("application/msgpack;dias.v1")
CONSUMED = (STATE, SAMPLES, CONSENSUS, SOURCES)


class ZenohTransport(Endpoint):
    """Robot ``robot_id`` of run ``run`` on an open session; call :meth:`start` first."""

    def __init__(
        self,
        session: zenoh.Session,
        run: str,
        robot_id: int,
        n_robots: int,
        *,
        loss: LossModel | None = None,
        bounds: Bounds | None = None,
    ) -> None:
        super().__init__(robot_id, n_robots, loss or LossModel(), bounds)
        self.session = session
        self.run = keys.check_run_name(run)
        self._peers: set[int] = set()
        self.field_alive = False
        self.id_taken = False  # another process holds our token
        self._declared: list = []
        self._token: zenoh.LivelinessToken | None = None
        self.membership = asyncio.Event()  # set on every liveliness change

    # -- lifecycle ---------------------------------------------------------------
    def start(self) -> None:
        """Declare the subscriptions (liveliness included); :meth:`announce` adds the token.

        Subscriptions come first so that whoever sees our token can reach us,
        and so that a robot already holding our id shows up in
        :attr:`id_taken` before we claim it.
        """
        loop = asyncio.get_running_loop()
        for kind in CONSUMED:
            self._declared.append(
                self.session.declare_subscriber(
                    keys.subscription(self.run, kind, self.robot_id),
                    to_loop(loop, lambda _key, data: self._receive(data)),
                    allowed_origin=zenoh.Locality.REMOTE,
                )
            )
        self._declared.append(
            self.session.liveliness().declare_subscriber(
                f"{keys.prefix(self.run)}/alive/*", self._liveliness_callback(loop), history=True
            )
        )

    def announce(self) -> None:
        """Declare our liveliness token: from now on peers count us alive."""
        self._token = self.session.liveliness().declare_token(keys.alive(self.run, self.robot_id))

    def stop(self) -> None:
        """Undeclare everything this transport declared (the session stays open)."""
        if self._token is not None:
            with contextlib.suppress(Exception):
                self._token.undeclare()
            self._token = None
        for entity in self._declared:
            with contextlib.suppress(Exception):
                entity.undeclare()
        self._declared.clear()

    def _liveliness_callback(self, loop: asyncio.AbstractEventLoop):
        def callback(sample: zenoh.Sample) -> None:
            key, put = str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(self._on_liveliness, key, put)

        return callback

    def _on_liveliness(self, key: str, put: bool) -> None:
        who = keys.parse_alive(key)
        if who == "field":
            self.field_alive = put
        elif who == self.robot_id:
            self.id_taken = put and self._token is None
        elif isinstance(who, int) and 0 <= who < self.n_robots:
            (self._peers.add if put else self._peers.discard)(who)
            if not put:
                self.inbox.wake()
        self.membership.set()
        self.membership = asyncio.Event()

    # -- Transport ---------------------------------------------------------------
    def alive(self) -> frozenset[int]:
        return frozenset(self._peers | {self.robot_id})

    async def publish(self, msg: Message) -> None:
        if msg.sender != self.robot_id:
            raise ValueError(f"robot {self.robot_id} cannot publish as {msg.sender}")
        if msg.kind in REQUEST_KINDS:
            raise ValueError("requests go through request(), not publish()")
        data = encode(msg, n_robots=self.n_robots)
        self.session.put(
            keys.topic(self.run, msg),
            data,
            encoding=ENCODING,
            congestion_control=zenoh.CongestionControl.BLOCK,
            express=True,
        )
        self.stats.published += 1

    async def request(self, msg: Message, timeout: float) -> Message | None:
        if msg.kind not in REQUEST_KINDS:
            raise ValueError(f"{msg.kind!r} is not a request kind")
        loop = asyncio.get_running_loop()
        done: asyncio.Future[bytes | None] = loop.create_future()
        replies: list[bytes] = []

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                replies.append(reply.ok.payload.to_bytes())

        def on_done() -> None:
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(_settle, replies[0] if replies else None)

        def _settle(value: bytes | None) -> None:
            if not done.done():
                done.set_result(value)

        self.session.get(
            keys.field_query(self.run, msg.kind),
            zenoh.handlers.Callback(on_reply, on_done),
            payload=encode(msg, n_robots=self.n_robots),
            encoding=ENCODING,
            timeout=timeout,
        )
        try:
            data = await asyncio.wait_for(done, timeout + 1.0)
        except asyncio.TimeoutError:
            data = None
        if data is None:
            self.stats.timeouts += 1
            return None
        reply = self._decode(data)
        if reply is None:
            return None
        if reply.kind != REPLY_OF[msg.kind] or reply.to not in (None, self.robot_id):
            self.stats.invalid += 1
            return None
        return reply
