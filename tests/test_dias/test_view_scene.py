"""The viewer's scene (dias.view.scene) against hostile and reordered input, and the live
view's front (dias.view.live) as a plain HTTP client sees it."""

from __future__ import annotations

import contextlib
import itertools
import json
import random
import socket
import urllib.error
import urllib.request
from dataclasses import replace

import numpy as np
import pytest

from dias.sim import run_name, simulate
from dias.view.live import LiveView, ViewError
from dias.view.scene import Scene
from fieldsim import paper_trial
from swarm.ports import free_port
from swarm.wire import keys
from swarm.wire.messages import ESTIMATE, JOIN, RUN, Message

ITERS = 12


@pytest.fixture(scope="module")
def run() -> tuple[str, list[Message]]:
    scenario = paper_trial("paper3", 0)
    messages: list[Message] = []
    simulate(scenario, max_iters=ITERS, recorder=messages.append)
    return run_name(scenario, 0), messages


def _frames(name: str, messages: list[tuple[str, Message]]) -> tuple[Scene, list]:
    scene = Scene(name)
    frames = []
    for key, msg in messages:
        frames += scene.feed(key, msg)[0]
    return scene, frames + scene.close()[0]


def _keyed(name: str, messages: list[Message]) -> list[tuple[str, Message]]:
    return [(keys.topic(name, m), m) for m in messages]


def _same(a, b) -> None:
    assert [f.t for f in a] == [f.t for f in b]
    for x, y in zip(a, b, strict=True):
        assert x.robots == y.robots and x.declared == y.declared and x.lost == y.lost
        assert np.array_equal(x.owner, y.owner) and np.array_equal(x.mean, y.mean)


def test_every_iteration_is_one_frame_with_every_robot(run) -> None:
    name, messages = run
    scene, frames = _frames(name, _keyed(name, messages))
    assert [f.t for f in frames] == list(range(ITERS)) and scene.dropped == 0
    for f in frames:
        assert sorted(f.robots) == [0, 1, 2] and f.lost == ()
        assert (f.owner >= 0).all()  # the cells cover the map


def test_frames_do_not_depend_on_the_order_within_an_iteration(run) -> None:
    name, messages = run
    keyed = _keyed(name, messages)
    rng = random.Random(1)

    def order(km: tuple[str, Message]) -> tuple:  # run events first, finishes last
        m = km[1]
        phase = 1 if m.kind != RUN else 2 if m.body["event"] == "finish" else 0
        return phase, m.t, rng.random()

    shuffled = sorted(keyed, key=order)
    assert shuffled != keyed
    _same(_frames(name, keyed)[1], _frames(name, shuffled)[1])


def test_hostile_messages_are_dropped_and_counted_and_change_nothing(run) -> None:
    name, messages = run
    keyed = _keyed(name, messages)
    est = next(m for m in messages if m.kind == ESTIMATE and m.sender == 0 and m.t == 3)
    hostile = [
        (keys.topic(name, est), replace(est, t=10**6)),  # far future
        (keys.topic(name, replace(est, sender=1)), est),  # robot 0's estimate on 1's key
        (keys.topic(name, replace(est, sender=7)), replace(est, sender=7)),  # no such robot
        ("dias/other-run/robot/0/estimate", est),  # another run: not even read
    ]
    first_at = next(i for i, (_, m) in enumerate(keyed) if m.kind == ESTIMATE)
    attacked = [*hostile, *keyed[:first_at], *hostile, *keyed[first_at:], *hostile]
    scene, frames = _frames(name, attacked)
    assert scene.dropped == 3 * (len(hostile) - 1)
    _same(frames, _frames(name, keyed)[1])


def test_one_robots_fake_start_cannot_decide_how_the_run_is_read(run) -> None:
    """Robot 1's start, sent first, claimed 1 iteration and a 10-point grid: the viewer
    showed 0 frames.  The inputs most robots announced are the ones drawn, here and in
    dias-report."""
    from agent.runinfo import RunInputs, agreed_inputs, start_event

    name, messages = run
    start = next(m for m in messages if m.kind == RUN and m.body["event"] == "start")
    genuine = RunInputs.from_dict(json.loads(start.body["info"]))
    fake = replace(genuine, max_iters=1, settings=replace(genuine.settings, grid_size=10))
    rest = [
        m for m in messages if not (m.kind == RUN and m.sender == 1 and m.body["event"] == "start")
    ]
    attacked = [start_event(1, fake), *rest]
    scene, frames = _frames(name, _keyed(name, attacked))
    _same(frames, _frames(name, _keyed(name, messages))[1])
    assert scene.setting is not None and scene.setting.inputs == genuine
    assert agreed_inputs({0: genuine, 1: fake, 2: genuine}) == genuine
    assert agreed_inputs({1: fake, 2: genuine}) == fake  # a tie: the lowest id's


def test_made_up_source_ids_are_not_kept(run) -> None:
    name, messages = run
    keyed = _keyed(name, messages)
    src = next(m for m in messages if m.kind == "sources")
    fake = replace(src, body={"ids": list(range(3, 3003)), "positions": [(1.0, 1.0)] * 3000})
    scene, frames = _frames(name, [*keyed, (keys.topic(name, fake), fake)])
    assert len(scene._declared) <= 3 and all(i < 3 for f in frames for i in f.declared)


def test_a_second_estimate_of_the_same_robot_and_iteration_is_not_believed(run) -> None:
    name, messages = run
    keyed = _keyed(name, messages)
    i, (key, est) = next(
        (i, km) for i, km in enumerate(keyed) if km[1].kind == ESTIMATE and km[1].t == 2
    )
    moved = replace(est, body={**est.body, "position": (9.0, 9.0)})
    scene, frames = _frames(name, [*keyed[: i + 1], (key, moved), *keyed[i + 1 :]])
    assert scene.dropped == 1 and frames[2].robots[est.sender].position == est.body["position"]


def test_a_robot_repeating_its_start_or_join_adds_no_line_to_the_progress(run) -> None:
    """A member (faulty or hostile) that sends its start event and one join again and again,
    each under its own key and believed, gets one 'rejoins' event and no second 'swarm
    formed' line: the progress output stays bounded."""
    import io

    from dias.progress import SceneProgress

    name, messages = run
    start = next(m for m in messages if m.kind == RUN and m.sender == 1)
    join = Message(JOIN, 1, 5)
    flood = [start] * 50 + [join] * 50
    scene, out = Scene(name), io.StringIO()
    progress = SceneProgress("dias-recorder", file=out, bar=False)
    events = []
    for key, msg in _keyed(name, [*messages[:40], *flood, *messages[40:]]):
        frames, evs = scene.feed(key, msg)
        progress(scene, frames, evs)
        events += evs
    starts = [e for e in events if e.kind == "start" and e.robot == 1]
    assert len(starts) > 1 and scene.dropped == 0  # the premise: the repeats were believed
    assert [e.kind for e in events].count("rejoin") == 1
    assert out.getvalue().count("swarm formed") == 1 and out.getvalue().count("rejoins") == 1


def test_an_asynchronous_run_is_one_frame_an_iteration_with_every_robot() -> None:
    """An async run's messages carry ticks, ten to an iteration, and robot 2 steps at a
    third of the others' rate: one frame per iteration, each robot at its latest step, none
    lost, nothing dropped, the WRMSE the run's scoring gives (dias.metrics), and the
    recorder's progress (deploy/local.sh's) says iterations, as dias-sim's does."""
    import io

    from agent.settings import Settings
    from dias.progress import SceneProgress

    scenario, messages = paper_trial("paper3", 0), []
    settings = Settings(sync="async", slowed="2:3")
    result = simulate(scenario, max_iters=ITERS, settings=settings, recorder=messages.append)
    steps = [len(trail) - 1 for trail in result["trajectories"]]
    assert max(m.t for m in messages) > 5 * ITERS and steps[2] < 0.5 * steps[0]  # premises
    name, out = run_name(scenario, 0), io.StringIO()
    scene, progress = Scene(name), SceneProgress("dias-recorder", file=out, bar=False)
    frames, events = [], []
    for key, msg in _keyed(name, messages):
        got = scene.feed(key, msg)
        progress(scene, *got)
        frames += got[0]
        events += got[1]
    frames += scene.close()[0]
    progress.close()
    assert [f.t for f in frames] == list(range(ITERS)) and scene.dropped == 0
    assert all(sorted(f.robots) == [0, 1, 2] and not f.lost for f in frames)
    assert not [e for e in events if e.kind == "lost"]
    assert [f.wrmse for f in frames] == result["wrmse"]
    assert f"done: {ITERS} iterations" in out.getvalue(), out.getvalue()


def test_the_front_serves_the_page_and_nothing_else() -> None:
    view = LiveView("127.0.0.1", free_port())
    try:
        with urllib.request.urlopen(view.url, timeout=10) as r:
            body = r.read()
            assert r.status == 200 and r.headers["Content-Type"].startswith("text/html")
        assert b"<canvas" in body and b"foxglove.sdk.v1" in body
        assert b"http://" not in body.replace(b'"ws://" + location.host', b"")  # no CDN
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(f"http://{view.front.address}/secret", timeout=10)
        assert e.value.code == 404
        big = urllib.request.Request(view.url, headers={"X-Pad": "a" * 20_000})
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(big, timeout=10)
        assert e.value.code == 431
    finally:
        view.close()


def _ask(view: LiveView, head: str, source: str = "127.0.0.1") -> tuple[socket.socket, str]:
    """Send a request head from ``source``; the open socket and the status line."""
    sock = socket.create_connection(
        ("127.0.0.1", view.front.port), timeout=10, source_address=(source, 0)
    )
    sock.sendall(head.encode())
    answer = b""
    while b"\r\n" not in answer:
        chunk = sock.recv(4096)
        if not chunk:
            break
        answer += chunk
    return sock, answer.split(b"\r\n", 1)[0].decode()


def _upgrade(host: str, path: str = "/", origin: str | None = None) -> str:
    lines = [
        f"GET {path} HTTP/1.1",
        f"Host: {host}",
        "Upgrade: websocket",
        "Connection: Upgrade",
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
        "Sec-WebSocket-Version: 13",
        "Sec-WebSocket-Protocol: foxglove.sdk.v1",
    ]
    lines += [f"Origin: {origin}"] if origin else []
    return "\r\n".join(lines) + "\r\n\r\n"


def test_a_foreign_host_or_origin_is_refused() -> None:
    """A page on evil.example in the operator's own browser streamed /truth before; a
    request naming another Host (DNS rebinding) got the page."""
    view = LiveView(
        "127.0.0.1", free_port(), names=["robots.lab"], origins=["https://app.foxglove.dev"]
    )
    here = view.front.address
    try:
        cases = {
            _upgrade(here): "101",  # no Origin: not a browser's page
            _upgrade(here, origin=f"http://{here}"): "101",  # the view's own page
            _upgrade(here, origin="https://app.foxglove.dev"): "101",  # allowed by the operator
            _upgrade(f"robots.lab:{view.front.port}"): "101",
            _upgrade(here, origin="http://evil.example"): "403",
            _upgrade(f"evil.example:{view.front.port}"): "403",
            "GET / HTTP/1.1\r\nHost: evil.example\r\n\r\n": "403",
            "GET / HTTP/1.1\r\n\r\n": "403",  # no Host at all
        }
        for head, status in cases.items():
            sock, line = _ask(view, head)
            sock.close()
            assert line.split(" ")[1] == status, (head.splitlines()[1:2], head[-60:], line)
    finally:
        view.close()


def test_the_operator_connects_while_16_idle_upgrades_are_held() -> None:
    """16 idle upgrades locked every other viewer out.  One address holds at most 8; the
    16 shared slots full, a 17th viewer is refused, and the operator's key still gets in."""
    from dias.view.front import MAX_CLIENTS, MAX_PER_ADDRESS

    view = LiveView("127.0.0.1", free_port())
    here = view.front.address
    held = []
    try:
        for k in range(MAX_CLIENTS):
            sock, line = _ask(view, _upgrade(here), f"127.0.0.{2 + k // MAX_PER_ADDRESS}")
            assert line.split(" ")[1] == "101", line
            held.append(sock)  # upgraded, and never reads or writes again
        sock, line = _ask(view, _upgrade(here), "127.0.0.1")
        sock.close()
        assert line.split(" ")[1] == "503", line  # the premise: every shared slot is taken
        sock, line = _ask(view, _upgrade(here), "127.0.0.2")
        sock.close()
        assert line.split(" ")[1] == "503", line  # and one address holds no more than 8
        sock, line = _ask(view, _upgrade(here, f"/?operator={view.front.token}"))
        held.append(sock)
        assert line.split(" ")[1] == "101", line
    finally:
        for sock in held:
            sock.close()
        view.close()


def test_a_taken_port_is_a_one_line_error() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        with pytest.raises(ViewError, match=r"cannot serve the view on 127\.0\.0\.1:"):
            LiveView("127.0.0.1", s.getsockname()[1])


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        kb = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
    return kb / 1024


@pytest.mark.slow
def test_a_viewer_that_stops_reading_never_blocks_or_bloats_the_logger() -> None:
    """A client subscribes to a channel and then reads nothing: 3000 messages of 10 kB
    (30 MB) are logged without the logger waiting, and what waits for the client is its
    bounded queue, not the 30 MB."""
    import json as _json
    import threading

    from websockets.sync.client import connect

    from dias.mcaplog import Schema
    from dias.view.draw import Packet

    view = LiveView("127.0.0.1", free_port())
    packet = Packet("/blob", "json", Schema("blob", "jsonschema", b"{}"), b"0" * 10_000)
    view.declare(packet)
    try:
        with connect(view.ws_url, subprotocols=["foxglove.sdk.v1"]) as ws:
            ws.recv(timeout=10)  # serverInfo
            advertised = _json.loads(ws.recv(timeout=10))["channels"]
            blob = next(c for c in advertised if c["topic"] == "/blob")
            sub = [{"id": 1, "channelId": blob["id"]}]
            ws.send(_json.dumps({"op": "subscribe", "subscriptions": sub}))
            for i in range(200):  # until the first message arrives: it is subscribed
                view.sink(packet, i)
                with contextlib.suppress(TimeoutError):
                    if isinstance(ws.recv(timeout=0.05), bytes):
                        break
            else:
                pytest.fail("the subscription never took")
            # from now on the client reads nothing (websockets stops reading the socket
            # once 16 frames wait, so the backlog is the server's, as with a stuck browser)
            before = _rss_mb()
            logger = threading.Thread(
                target=lambda: [view.sink(packet, i) for i in range(3000)], daemon=True
            )
            logger.start()
            logger.join(60)
            assert not logger.is_alive(), "logging waited for the viewer"
            assert _rss_mb() - before < 15, "what was logged piled up in memory"
    finally:
        view.close()


def test_a_replay_plays_a_long_pause_as_two_seconds(monkeypatch) -> None:
    """A recording whose log times jump (here by 10^6 s) does not stall dias-view: on a
    clock of the test's own, the pauses played are 0.1 s, MAX_PAUSE_S and 0.1 s."""
    import dias.view.replay as replay
    from dias.mcaplog import Schema
    from dias.view.draw import Packet

    class Clock:
        now = 0.0

        def monotonic(self) -> float:
            return self.now

        def sleep(self, seconds: float) -> None:
            self.now += seconds

    clock = Clock()
    monkeypatch.setattr(replay, "time", clock)
    sent: list[tuple[float, int]] = []

    class Sink:
        def sink(self, packet: Packet, ns: int) -> None:
            sent.append((clock.now, ns))

    p = Packet("/x", "json", Schema("x", "jsonschema", b"{}"), b"{}")
    times = [0, 100_000_000, 10**15, 10**15 + 100_000_000]  # 0.1 s, 10^6 s, 0.1 s
    replay.play(Sink(), [(p, t) for t in times], speed=1.0)  # type: ignore[arg-type]
    gaps = [b[0] - a[0] for a, b in itertools.pairwise(sent)]
    assert [ns for _, ns in sent] == times
    assert gaps == pytest.approx([0.1, replay.MAX_PAUSE_S, 0.1])
