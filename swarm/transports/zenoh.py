"""The Zenoh backend (``--transport zenoh``): one robot's Transport over a Zenoh session.

Same interface and same receive path (:class:`swarm.link.endpoint.Endpoint`) as
the memory bus; what differs is only how bytes travel:

* publishes are Zenoh puts on ``swarm.wire.keys.topic``, congestion control BLOCK
  (nothing dropped silently by a full queue) and ``express`` (sent at once);
* the robot subscribes to the kinds it consumes, addressed ones only for it; Zenoh's
  threads hand the bytes to the loop through a bounded :class:`~swarm.net.zsession.Intake`
  (over its kind's size cap, or while too much waits: dropped unread, counted), and
  the receive path checks each message against its key;
* peers are known from liveliness tokens; a vanished token wakes every collect;
* field requests are queries on the robot's own key (``field/<kind>/<id>``, the only
  one its certificate may query); the deadlines stand still while the field is away;
* joining (``async with``) opens the session, declares the subscriptions, checks that
  no live process holds our id, then declares our token; leaving closes it all.

As a backend module (swarm.transports): :func:`add_arguments`, :func:`open_transport`.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import sys
import time
from collections.abc import Callable

import zenoh

from swarm.link.endpoint import Endpoint
from swarm.link.loss import LossModel
from swarm.link.transport import (
    FieldUnavailable,
    RobotIdTaken,
    RobotSpec,
    SwarmIncomplete,
    SwarmRunning,
    missing_parts,
)
from swarm.link.world_clock import WorldClock
from swarm.net import pki
from swarm.net.zsession import (
    ENCODING,
    Intake,
    add_zenoh_arguments,
    alive_to_loop,
    call_on_loop,
    close_session,
    config_from_args,
    open_session,
    warn_if_insecure,
)
from swarm.wire import keys
from swarm.wire.codec import encode
from swarm.wire.geometry import Bounds
from swarm.wire.messages import CONSENSUS, PEER_KINDS, REPLY_OF, REQUEST_KINDS, SIZE_CAPS, Message

SETTLE_S = 0.2  # for subscriptions and tokens to settle; before leaving, for the last puts
FIELD_WAIT_S = 30.0  # how long a robot waits, by default, for a field gone to come back
FIELD_GONE_S = 0.5
"""After an unanswered request, how long to wait for the field's token to go: a field that
died (wait for it) or one that did not answer (give up)."""


class ZenohTransport(Endpoint):
    """Robot ``robot_id`` of run ``run``; ``async with`` opens the session and joins.
    ``join_timeout`` bounds how long joining waits to be connected (the field seen) before
    checking that no live process holds our id.  With ``exclusive_id`` off (a secure run,
    where only a copy of our key can hold it), such a process is warned about, not obeyed:
    a second session under our identity cannot keep us out."""

    def __init__(
        self,
        config: zenoh.Config,
        run: str,
        robot_id: int,
        n_robots: int,
        *,
        loss: LossModel | None = None,
        bounds: Bounds | None = None,
        join_timeout: float = 30.0,
        settle: float = SETTLE_S,
        best_effort_gossip: bool = False,
        field_wait: float = FIELD_WAIT_S,
        exclusive_id: bool = True,
    ) -> None:
        super().__init__(robot_id, n_robots, loss or LossModel(), bounds, run=run)
        self.exclusive_id = exclusive_id  # a live holder of our id refuses the start
        self.config = config
        self.label = f"run {self.run!r}"
        self.join_timeout = join_timeout
        self.settle = settle
        self.session: zenoh.Session | None = None
        self._peers: set[int] = set()
        self.field_alive = False
        self.id_taken = False  # another process holds our token
        self._declared: list = []
        self._token: zenoh.LivelinessToken | None = None
        self._short: zenoh.LivelinessToken | None = None  # we went on without some robots
        self._short_peers: set[int] = set()  # peers that did
        # Off by default: measured on loopback TCP, Zenoh drops best-effort messages when
        # the machine is loaded, which would make a run depend on the machine's load.
        self.best_effort_gossip = best_effort_gossip
        self.field_wait = field_wait
        self.inbox.clock = self.world_time = WorldClock(field_wait)  # stops while no field
        self._gossip: dict[str, zenoh.Publisher] = {}  # best effort, one per recipient
        self.membership = asyncio.Event()  # set on every liveliness change

    # -- lifecycle ---------------------------------------------------------------
    async def __aenter__(self) -> ZenohTransport:
        """Open the session, declare the subscriptions, claim our id, declare the token."""
        self.session = await asyncio.to_thread(open_session, self.config)
        try:
            self._declare()
            # A robot already holding our id shows in the liveliness history, one callback per
            # token: once the field is seen, SETTLE_S more for ours (measured: a liveliness
            # query right after the session opened answered nothing though the history had it).
            await self._wait_for(lambda: self.field_alive or self.id_taken, self.join_timeout)
            await self._wait_for(lambda: self.id_taken, SETTLE_S)
            if self.id_taken or await asyncio.to_thread(self._id_in_use):
                taken = f"robot id {self.robot_id} is already running in run {self.run!r}"
                if self.exclusive_id:
                    raise RobotIdTaken(taken)
                # only a copy of this robot's key can do that: refusing to start would let
                # the copy displace us, so carry on, as the peers cannot tell us apart anyway
                print(
                    f"warning: {taken} (a second session with robot-{self.robot_id}'s "
                    "certificate: a copy of its key); carrying on",
                    file=sys.stderr,
                )
            self._announce()
        except BaseException:
            await self._leave()
            raise
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, *_: object) -> None:
        try:
            if exc_type is None:
                await asyncio.sleep(self.settle)  # let the last puts leave first
        finally:
            await self._leave()

    async def wait_for_swarm(self, timeout: float, min_robots: int | None = None) -> frozenset[int]:
        """Until every robot 0..N-1 and the field hold liveliness tokens, then settle.  With
        ``min_robots``, after ``timeout`` go on with those there; our token ``alive/<id>/short``
        tells one that comes later to join as a restarted robot (:class:`SwarmRunning`, when
        most of its peers hold one: one peer's token alone cannot send everyone that way).
        Robots whose timeouts end as a late one appears may disagree on whether it came in
        time: one that started with it stops waiting for it at its join (one deadline)."""
        want = frozenset(range(self.n_robots))
        missing: frozenset[int] = frozenset()
        if not await self._wait_for(lambda: self.alive() == want and self.field_alive, timeout):
            missing = want - self.alive()
            enough = min_robots is not None and len(want) - len(missing) >= min_robots
            if not (enough and self.field_alive):
                raise SwarmIncomplete(
                    f"robot {self.robot_id}: gave up waiting for "
                    f"{missing_parts(missing, not self.field_alive)} of run "
                    f"{self.run!r} (are they started, with the same --run, and is a --connect "
                    f"endpoint reachable?)"
                )
            for robot in missing:
                self.lost(robot)
            self._short = self.session.liveliness().declare_token(
                keys.short_start(self.run, self.robot_id)
            )
        self.running = True
        await asyncio.sleep(self.settle)  # the peers' subscriptions (and short tokens) settle
        peers = self.alive() - {self.robot_id}
        most = 2 * len(self._short_peers & peers) > len(peers)
        if not missing and min_robots is not None and most:
            raise SwarmRunning(f"robot {self.robot_id}: the swarm has started without it")
        return missing

    def _declare(self) -> None:
        """Declare the subscriptions (liveliness included) before :meth:`_announce` adds our
        token, so that whoever sees it can reach us, and a robot already holding our id shows
        up in :attr:`id_taken` before we claim it."""
        loop = asyncio.get_running_loop()
        intake = Intake(
            loop,
            self._receive,
            self.stats,
            sender_of=lambda key: keys.sender_of(self.run, key, self.n_robots),
        )
        for kind in PEER_KINDS:
            self._declared.append(
                self.session.declare_subscriber(
                    keys.subscription(self.run, kind, self.robot_id),
                    intake.callback(SIZE_CAPS[kind]),
                    allowed_origin=zenoh.Locality.REMOTE,
                )
            )
        self._declared.append(
            self.session.liveliness().declare_subscriber(
                f"{keys.prefix(self.run)}/alive/**",  # alive/<id> and alive/<id>/short
                alive_to_loop(loop, self._on_liveliness),
                history=True,
            )
        )

    def _id_in_use(self) -> bool:
        """Whether a live process already holds our token (a blocking liveliness query)."""
        replies = self.session.liveliness().get(keys.alive(self.run, self.robot_id), timeout=1.0)
        return any(r.ok is not None for r in replies)

    def _announce(self) -> None:  # our liveliness token: from now on peers count us alive
        self._token = self.session.liveliness().declare_token(keys.alive(self.run, self.robot_id))

    async def _leave(self) -> None:
        """Undeclare everything this transport declared, then close the session."""
        for token in (self._short, self._token):
            if token is not None:
                with contextlib.suppress(Exception):
                    token.undeclare()
        self._token = self._short = None
        for entity in self._declared:
            with contextlib.suppress(Exception):
                entity.undeclare()
        self._declared.clear()
        if self.session is not None:
            await close_session(self.session)

    async def _wait_for(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Until ``condition()`` holds, re-checked at every liveliness change; False on
        timeout."""
        deadline = time.monotonic() + timeout
        while not condition():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(self.membership.wait(), left)
        return True

    def _on_liveliness(self, key: str, put: bool) -> None:
        if key.endswith("/short"):  # a peer went on without some of the swarm
            who = keys.parse_alive(key.removesuffix("/short"))
            if isinstance(who, int):
                (self._short_peers.add if put else self._short_peers.discard)(who)
            return
        who = keys.parse_alive(key)
        if who == "field":
            if self.running and not put:
                self.world_time.away()
            elif put:
                self.world_time.back()
            self.field_alive = put
        elif who == self.robot_id:
            self.id_taken = put and self._token is None
        elif isinstance(who, int) and 0 <= who < self.n_robots:
            (self._peers.add if put else self._peers.discard)(who)
            if not put:
                if self.running:
                    self.lost(who)
                self.inbox.wake()
        self.membership.set()
        self.membership = asyncio.Event()

    # -- Transport ---------------------------------------------------------------
    def alive(self) -> frozenset[int]:
        return frozenset(self._peers | {self.robot_id})

    async def publish(self, msg: Message) -> None:
        """Put ``msg`` on its key, reliably; with ``best_effort_gossip`` the gossip goes best
        effort, over a UDP link where there is one (deploy/netns.sh), and may be lost."""
        self._check_publish(msg)
        data = encode(msg, n_robots=self.n_robots)
        if msg.kind == CONSENSUS and self.best_effort_gossip:
            key = keys.topic(self.run, msg)
            if key not in self._gossip:
                self._gossip[key] = self.session.declare_publisher(
                    key,
                    encoding=ENCODING,
                    congestion_control=zenoh.CongestionControl.BLOCK,
                    express=True,
                    reliability=zenoh.Reliability.BEST_EFFORT,
                )
                self._declared.append(self._gossip[key])
            self._gossip[key].put(data)
        else:
            self.session.put(
                keys.topic(self.run, msg),
                data,
                encoding=ENCODING,
                congestion_control=zenoh.CongestionControl.BLOCK,
                express=True,
            )
        self.stats.published += 1

    async def request(self, msg: Message, timeout: float) -> Message | None:
        """Ask the field; while it is away (its token gone: killed, restarting), wait up to
        ``field_wait`` s in all for it (then :class:`FieldUnavailable`), and ask again.  A
        request unanswered while the field is there is None."""
        if msg.kind not in REQUEST_KINDS:
            raise ValueError(f"{msg.kind!r} is not a request kind")
        deadline = time.monotonic() + self.field_wait
        while True:
            if not await self._wait_for(lambda: self.field_alive, deadline - time.monotonic()):
                raise FieldUnavailable(
                    f"robot {self.robot_id}: the field has been gone for {self.field_wait:g} s "
                    "(dias-agent --field-wait)"
                )
            reply = await self._query(msg, timeout)
            if reply is not None or time.monotonic() >= deadline:
                return reply
            # a field killed during the query is noticed at once (its socket closes)
            await self._wait_for(lambda: not self.field_alive, FIELD_GONE_S)
            if self.field_alive:
                return None

    async def _query(self, msg: Message, timeout: float) -> Message | None:
        loop = asyncio.get_running_loop()
        done: asyncio.Future[bytes | None] = loop.create_future()
        replies: list[bytes] = []
        cap = SIZE_CAPS[REPLY_OF[msg.kind]]

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None and len(reply.ok.payload) <= cap and not replies:
                replies.append(reply.ok.payload.to_bytes())

        def on_done() -> None:
            call_on_loop(loop, _settle, replies[0] if replies else None)

        def _settle(value: bytes | None) -> None:
            if not done.done():
                done.set_result(value)

        self.session.get(
            keys.field_query(self.run, msg.kind, self.robot_id),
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
        return self._reply(msg, data)


# -- the backend module interface (swarm.transports) -----------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """--run, --listen, --connect and --zenoh-config, the same as every other process's,
    and --best-effort-gossip."""
    add_zenoh_arguments(parser, title="network (--transport zenoh)")
    parser.add_argument(
        "--best-effort-gossip",
        action="store_true",
        help="publish the gossip best-effort: with a UDP link to a peer (a Zenoh config with "
        "transport/unicast/max_links 2 and udp/ endpoints, as deploy/netns.sh makes) it "
        "goes over UDP and can really be lost.  Off by default: Zenoh also drops "
        "best-effort messages on a loaded machine, even over TCP",
    )
    parser.add_argument(
        "--field-wait",
        type=float,
        default=FIELD_WAIT_S,
        metavar="SECONDS",
        help="how long to wait for a field that went away (killed, restarting with "
        f"dias-fieldsim --memory) to come back before giving up (default {FIELD_WAIT_S:g})",
    )


def open_transport(
    args: argparse.Namespace, spec: RobotSpec, cls: type[ZenohTransport] = ZenohTransport
) -> ZenohTransport:
    """``spec``'s transport from the options of :func:`add_arguments` (as ``cls``, a subclass
    that changes what a robot does on the wire, say); ValueError for a bad --run and
    ZenohSetupError for a bad configuration."""
    run = keys.check_run_name(args.run)
    if not 0 < args.field_wait <= 86_400:  # also refuses NaN
        raise ValueError(f"--field-wait must be in (0, 86400] seconds, got {args.field_wait}")
    identity = pki.robot_identity(spec.robot_id)
    config = config_from_args(args, identity)
    warn_if_insecure(args, identity)
    return cls(
        config,
        run,
        spec.robot_id,
        spec.n_robots,
        loss=spec.loss,
        bounds=spec.bounds,
        best_effort_gossip=args.best_effort_gossip,
        field_wait=args.field_wait,
        join_timeout=spec.join_timeout,
        exclusive_id=args.certs is None,
    )
