"""``dias-fieldsim``: the ground truth of a run, served over Zenoh.

The only process that knows where the sources are.  It answers the robots'
``measure``, ``detect`` and ``status`` queries with the same
:class:`~fieldsim.service.FieldService` and seeded noise as the in-process
swarm, so a robot gets the same bits from either.  A request is answered only
if it came on the asking robot's own key (``field/<kind>/<id>``, which in a
secure run only that robot may query) and the world allows it (the speed
bound, ids found).  It holds the liveliness
token ``dias/<run>/alive/field`` (robots wait for it before starting) and
publishes the scenario as a ``run`` message whenever a robot joins, so a
recorder started at any time before the robots has it.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import signal
import sys
import threading
import time
from pathlib import Path

import zenoh

from fieldsim.cli_args import (
    OneLineParser,
    add_scenario_arguments,
    load_scenario,
)
from fieldsim.scenario import Scenario, ScenarioError, fingerprint, load_json
from fieldsim.service import MAX_LEAD, MAX_STEP, FieldService, scenario_event
from swarm.cliutil import UsageError, add_config_argument, one_line, run_tool, write_new
from swarm.net import pki
from swarm.net.gate import Gate, gated_listen
from swarm.net.lifetime import RunEnd, add_lifetime_arguments, watch_robots
from swarm.net.zsession import (
    ENCODING,
    ZenohSetupError,
    add_zenoh_arguments,
    close_session,
    config_from_args,
    open_session,
    warn_if_insecure,
)
from swarm.wire import keys
from swarm.wire.codec import decode, encode
from swarm.wire.messages import REQUEST_KINDS, SIZE_CAPS, InvalidMessage

PROG = "dias-fieldsim"
IDLE_S = 10.0
"""A robot that has asked the field nothing for this long (seconds) no longer holds the
others' sensing back (:data:`fieldsim.service.MAX_LEAD`); its next request counts it in."""
SAVE_EVERY_S = 0.25
"""How stale the remembered whereabouts may be (seconds); new source ids are saved at once."""


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description="Serve one scenario's field to the robots of a run over Zenoh: noisy "
        "measurements, source detection and the end-of-run status. Runs until the robots have "
        "gone (--grace) or SIGINT/SIGTERM.",
    )
    add_config_argument(p, "the run, scenario and the field's network options")
    add_scenario_arguments(p)
    p.add_argument(
        "--found-radius",
        type=float,
        metavar="D",
        help="override the scenario's found radius d (the agents' -p found_radius)",
    )
    p.add_argument(
        "--max-step",
        type=float,
        default=MAX_STEP,
        metavar="F",
        help="the robots' speed bound: a robot senses at most F times the map's larger side "
        f"from where it last sensed, per iteration; farther requests are refused (default "
        f"{MAX_STEP:g})",
    )
    p.add_argument(
        "--max-lead",
        type=int,
        default=MAX_LEAD,
        metavar="N",
        help="how many iterations a robot's sensing may run ahead of the other robots' latest "
        f"(those present: not left, and heard from in the last {IDLE_S:g} s); requests "
        f"further ahead are refused (default {MAX_LEAD})",
    )
    p.add_argument(
        "--memory",
        type=Path,
        metavar="FILE",
        help="keep what the field remembers of the run (where and when each robot last "
        "sensed, the source ids handed out) in FILE, rewritten after every answer; a field "
        "restarted with the same FILE, run, scenario and seed carries the run on, and the "
        "robots wait for it (dias-agent --field-wait)",
    )
    add_zenoh_arguments(p)
    add_lifetime_arguments(p, "exit")
    p.add_argument("--quiet", action="store_true", help="no log lines on stderr")
    return p


class FieldServer:
    """Queryables over a FieldService; request handling runs on Zenoh's threads."""

    def __init__(
        self,
        session: zenoh.Session,
        run: str,
        service: FieldService,
        memory: FieldMemory | None = None,
    ) -> None:
        self.session = session
        self.run = run
        self.service = service
        self.memory = memory
        scenario = service.truth.scenario
        self.bounds = scenario.map
        self.n_robots = scenario.n_robots
        self.invalid = 0
        self.forged = 0
        self._lock = threading.Lock()
        self._declared: list = []
        self.gone: set[int] = set()  # robots that joined and left (their token went)
        self._started = time.monotonic()
        self._heard: dict[int, float] = {}  # robot -> when it last asked or joined
        service.present = self.present

    def present(self) -> list[int]:
        """The robots whose time the others may lead (called under the lock): every robot
        except those that left and those silent for :data:`IDLE_S` (a robot stalled or
        cut off must not hold the swarm's sensing back)."""
        now = time.monotonic()
        return [
            j
            for j in range(self.n_robots)
            if j not in self.gone and now - self._heard.get(j, self._started) < IDLE_S
        ]

    def joined(self, robot: int, put: bool) -> None:
        """A robot's liveliness token came (it counts again) or went (it left)."""
        with self._lock:
            if put:
                self.gone.discard(robot)
                self._heard[robot] = time.monotonic()
            else:
                self.gone.add(robot)

    def _handler(self, kind: str):
        def on_query(query: zenoh.Query) -> None:
            payload = query.payload
            if payload is None or len(payload) > SIZE_CAPS[kind]:
                self._reject(query, "invalid request: missing or too large")
                return
            try:
                msg = decode(payload.to_bytes(), bounds=self.bounds, n_robots=self.n_robots)
                if msg.kind != kind:
                    raise InvalidMessage(f"a {msg.kind!r} message sent to the {kind} queryable")
            except InvalidMessage as e:
                self._reject(query, f"invalid request: {e}")
                return
            if keys.query_sender(self.run, kind, str(query.key_expr)) != msg.sender:
                self._reject(query, "forged request: the key names another robot", forged=True)
                return
            with self._lock:
                self._heard[msg.sender] = time.monotonic()
                reply = self.service.handle(msg)
                if self.memory is not None:
                    self.memory.save(self.service)
            if reply is None:  # a kind the service does not serve: a bug, not input
                query.reply_err(b"not served")
                return
            query.reply(query.key_expr, encode(reply), encoding=ENCODING)

        return on_query

    def _reject(self, query: zenoh.Query, why: str, forged: bool = False) -> None:
        with self._lock:
            if forged:
                self.forged += 1
            else:
                self.invalid += 1
        query.reply_err(why.encode())

    def start(self) -> None:
        self._declared.append(
            self.session.declare_queryable(f"{keys.prefix(self.run)}/field/info", self._info)
        )
        for kind in sorted(REQUEST_KINDS):
            self._declared.append(
                self.session.declare_queryable(
                    keys.field_query(self.run, kind, "*"), self._handler(kind)
                )
            )
        self._declared.append(
            self.session.liveliness().declare_token(keys.alive(self.run, "field"))
        )

    def _info(self, query: zenoh.Query) -> None:
        """Plain JSON for the supervisor and third-party tools (``zenoh get``); no ground
        truth.  In a secure run only the supervisor may ask."""
        truth = self.service.truth
        with self._lock:
            info = {
                "run": self.run,
                "scenario": truth.scenario.name,
                "map": truth.scenario.map,
                "robots": self.n_robots,
                "seed": truth.seed,
                "requests": self.service.requests,
                "invalid": self.invalid,
                "forged": self.forged,
                "refused": self.service.refused,
            }
        query.reply(
            query.key_expr, json.dumps(info).encode(), encoding=zenoh.Encoding.APPLICATION_JSON
        )

    def publish_scenario(self) -> None:
        truth = self.service.truth
        msg = scenario_event(truth.scenario, truth.seed)
        self.session.put(
            keys.topic(self.run, msg),
            encode(msg),
            encoding=ENCODING,
            congestion_control=zenoh.CongestionControl.BLOCK,
        )

    def stop(self) -> None:
        for entity in reversed(self._declared):
            with contextlib.suppress(Exception):
                entity.undeclare()
        self._declared.clear()


class FieldMemory:
    """The field's memory in a file, bound to its run, scenario and seed: written to a
    temporary file and renamed over the old one, so a killed field leaves a whole file.

    A newly handed-out source id is written at once (a restarted field must answer for
    it); the robots' whereabouts at most every :data:`SAVE_EVERY_S`.  Older whereabouts
    only loosen the speed bound over the gap (a robot may move ``step`` per iteration
    since the time remembered), so this costs the swarm no refusal and the field, measured,
    about 6% of the swarm's rate when it wrote after every answer."""

    def __init__(self, path: Path, run: str, service: FieldService) -> None:
        self.path = path
        truth = service.truth
        self.owner = {"run": run, "scenario": fingerprint(truth.scenario), "seed": truth.seed}
        self._saved_at = -math.inf
        self._saved_ids = -1

    def load(self, service: FieldService) -> bool:
        """Take up the file's memory if there is one (True); UsageError if it is unreadable
        or another run's."""
        if not self.path.exists():
            return False
        origin = f"--memory {self.path}"
        try:
            if self.path.stat().st_size > 16 * 2**20:
                raise UsageError(f"{origin}: larger than 16 MiB")
            data = load_json(self.path.read_text("utf-8"), origin)
            if not isinstance(data, dict) or data.get("owner") != self.owner:
                raise UsageError(f"{origin} is another run's (run, scenario or seed differ)")
            service.recall(data.get("memory"))
        except (OSError, UnicodeDecodeError, ScenarioError) as e:
            raise UsageError(f"{origin}: {one_line(e)}") from None
        except ValueError as e:
            raise UsageError(f"{origin}: {e}") from None
        return True

    def save(self, service: FieldService) -> None:
        now = time.monotonic()
        if len(service.issued) == self._saved_ids and now - self._saved_at < SAVE_EVERY_S:
            return
        self._saved_at, self._saved_ids = now, len(service.issued)
        text = json.dumps({"owner": self.owner, "memory": service.memory()})
        write_new(self.path, text.encode("utf-8"))


async def serve(args: argparse.Namespace) -> int:
    scenario = load_scenario(args)
    if args.found_radius is not None:
        scenario = scenario.with_found_radius(args.found_radius)
    keys.check_run_name(args.run)
    service = FieldService(scenario, args.seed, args.max_step, args.max_lead)  # checks both
    memory = None if args.memory is None else FieldMemory(args.memory, args.run, service)
    resumed = memory is not None and memory.load(service)
    # every robot joins here: a gate keeps handshake-less connections from Zenoh
    with gated_listen(args.listen) as (listen, gates):
        return await _serve(args, scenario, service, memory, resumed, listen, gates)


async def _serve(
    args: argparse.Namespace,
    scenario: Scenario,
    service: FieldService,
    memory: FieldMemory | None,
    resumed: bool,
    listen: list[str],
    gates: list[Gate],
) -> int:
    config = config_from_args(
        argparse.Namespace(**{**vars(args), "listen": listen}), pki.FIELD_IDENTITY
    )
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    session = await asyncio.to_thread(open_session, config)
    warn_if_insecure(args, pki.FIELD_IDENTITY)
    server = FieldServer(session, args.run, service, memory)
    end = RunEnd(stop, args.grace, args.stay)

    def on_robot(who: int, put: bool) -> None:
        server.joined(who, put)
        if put:
            server.publish_scenario()
        end.robot(who, put)

    try:
        server.start()
        watcher = watch_robots(session, args.run, on_robot)
        server.publish_scenario()
        if not args.quiet:
            print(
                f"{PROG}: serving {scenario.name} ({len(scenario.sources)} sources, "
                f"{scenario.n_robots} robots, seed {args.seed}) for run {args.run}"
                + (f", carrying on from {args.memory}" if resumed else ""),
                file=sys.stderr,
            )
        await stop.wait()
        watcher.undeclare()
    finally:
        server.stop()
        await close_session(session)
    if not args.quiet:
        print(
            f"{PROG}: answered {server.service.requests} requests for "
            f"{len(end.seen_robots)} robots; "
            f"dropped {server.invalid} invalid, {server.forged} forged and "
            f"{server.service.refused} refused (out of reach or ahead of the swarm)"
            + (
                f"; its gate closed {sum(g.refused for g in gates)} connections that "
                "started no TLS handshake"
                if gates
                else ""
            ),
            file=sys.stderr,
        )
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_tool(
        PROG,
        build_parser(),
        argv,
        lambda args: asyncio.run(serve(args)),
        bad_input=(ScenarioError, ZenohSetupError, ValueError),
        config=lambda rf, _argv: rf.for_field(),
    )


if __name__ == "__main__":
    raise SystemExit(main())
