"""A ROS 2 robot as the brain's body (``dias-agent --body ros2``), spoken to in rmw_zenoh's
wire format on a Zenoh session of its own: no ROS install on the dias side.

Under the robot's namespace (``--ros-namespace``, default ``/robot_<id>``) the body's node
``dias_agent`` subscribes to the robot's pose (``odom``: ``nav_msgs/Odometry``, or a
``PoseStamped`` or AMCL's ``PoseWithCovarianceStamped``) and its concentration reading
(``gas``: ``std_msgs/Float64``), and each iteration publishes a velocity (``cmd_vel``, in
the robot's frame) and a goal (``goal_pose``).  The robots still gossip over dias's own
keys; sources are confirmed by the field server (simulation), or from the robot's own
measurements (``-p confirm=measured``, for a world with no field to ask).

How the brain's control becomes a command: the brain plans on the authors' double
integrator on the unit square, one step an iteration.  The body steps that model once and
sends the velocity it leads to, in m/s: one iteration is ``--ros-step`` seconds of the
robot's time.  A holonomic robot takes it as it is; a differential-drive one
(``--ros-drive unicycle``) gets the forward speed along its heading and the turn that
faces the velocity in one step.  The brain's next state is where the robot reports it is.

Two ways to keep time (``--ros-sync``):

``step``    each command starts one step of the robot, which then reports its reading
            and pose; the body waits for that pose (``dias-ros2-robot --clock step``:
            a run is then as reproducible as the simulation);
``latest``  the robot runs on its own clock (a real one); the body takes the latest pose
            and a reading newer than the last, and ``--period`` sets the control rate.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields

import numpy as np

from agent.bodies.sim import FieldLink
from agent.control.dynamics import DoubleIntegrator
from agent.estimate.grid import Grid
from agent.settings import Settings
from swarm.cliutil import number
from swarm.link.transport import Transport
from swarm.net.zsession import call_on_loop, make_config, open_session
from swarm.ros2 import messages as rm
from swarm.ros2 import options as opts
from swarm.ros2 import wire
from swarm.ros2.node import RosNode

DEFAULT_ROUTER = "tcp/localhost:7447"
"""Where rmw_zenoh's router (``ros2 run rmw_zenoh_cpp rmw_zenohd``) listens by default."""
KEPT_READINGS = 16
"""Readings kept to be paired with a pose (step mode); older ones are let go."""
FIRST_POSE_S = 30.0
"""How long the body waits for the robot's first pose (a robot that is still starting)."""


@dataclass(frozen=True)
class Options:
    """The ROS side of one robot: names, types and how time is kept."""

    domain: int = 0
    namespace: str = "/robot_0"
    pose: str = "odom"
    pose_type: str = rm.ODOMETRY
    reading: str = "gas"
    reading_type: str = rm.FLOAT64
    cmd_vel: str = "cmd_vel"
    cmd_vel_type: str = rm.TWIST
    goal: str = "goal_pose"
    command: str = "both"  # velocity, goal or both
    drive: str = "holonomic"  # or unicycle
    sync: str = "step"  # or latest
    step: float = 1.0
    frame: str = "map"


class Ros2Body:
    """Robot ``robot_id`` reached over ROS 2 topics; see the module docstring."""

    def __init__(
        self,
        robot_id: int,
        start: tuple[float, float],
        grid: Grid,
        node: RosNode,
        field: FieldLink,
        options: Options,
        timeout: float,
        dynamics: DoubleIntegrator | None = None,
    ) -> None:
        self.id = robot_id
        self.grid = grid
        self.node = node
        self.field = field
        self.options = options
        self.timeout = timeout
        self.dynamics = dynamics or DoubleIntegrator()
        # m/s of the robot per unit-square velocity of the model (a step is --ros-step seconds)
        self._speed = self.dynamics.dt * self.dynamics.velocity_gain * grid.extent / options.step
        self._state = np.concatenate([grid.to_unit(start), np.zeros(2)])
        self._loop = asyncio.get_running_loop()
        self._news = asyncio.Event()
        self._pose: rm.Pose | None = None
        self._reading: float | None = None
        self._by_time: dict[int, float | None] = {}  # the latest readings, by source time
        self._readings = 0  # how many readings came
        self._sensed = 0  # readings seen when the brain last sensed
        self._steps: int | None = None  # the robot's steps done, in step mode
        self.dropped = 0  # poses or readings that were not finite
        self.stale = 0  # iterations without a fresh pose or reading in time
        self.latency_ms: list[float] = []  # from a command to the pose it led to (step)
        o = options
        node.subscribe(o.pose, o.pose_type, self._from_zenoh(self._on_pose, o.pose_type))
        node.subscribe(
            o.reading, o.reading_type, self._from_zenoh(self._on_reading, o.reading_type),
            wire.SENSOR_QOS,
        )  # fmt: skip
        self._cmd_vel = node.publisher(o.cmd_vel, o.cmd_vel_type) if o.command != "goal" else None
        self._goal = node.publisher(o.goal, rm.POSE_STAMPED) if o.command != "velocity" else None

    # -- from Zenoh's thread -----------------------------------------------------
    def _from_zenoh(self, handle, ros_type: str):
        read = rm.read_pose if ros_type in rm.POSE_TYPES else rm.read_scalar

        def on_message(message, when: int) -> None:
            call_on_loop(self._loop, handle, read(ros_type, message), when)

        return on_message

    def _on_pose(self, pose: rm.Pose, _when: int) -> None:
        if not pose.finite():
            self.dropped += 1
            return
        self._pose = pose
        self._news.set()

    def _on_reading(self, value: float, when: int) -> None:
        """A reading; one that is not finite says there is none for its time."""
        if not math.isfinite(value):
            self.dropped += 1
            self._by_time[when] = None
        else:
            self._reading = value
            self._readings += 1
            self._by_time[when] = value
        while len(self._by_time) > KEPT_READINGS:
            del self._by_time[next(iter(self._by_time))]
        self._news.set()

    def _paired(self) -> float | None:
        """The reading of the latest pose's step (in step mode both carry its time)."""
        return None if self._pose is None else self._by_time.get(self._pose.stamp_ns)

    async def _until(self, ready, timeout: float) -> bool:
        """Wait until ``ready()`` (checked on each pose or reading), at most ``timeout``."""
        deadline = time.monotonic() + timeout
        while not ready():
            self._news.clear()
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            try:
                await asyncio.wait_for(self._news.wait(), left)
            except asyncio.TimeoutError:
                return ready()
        return True

    # -- the Body contract -------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        return self._state

    def _take_pose(self) -> None:
        """The brain's state from the latest pose: where the robot says it is (on the map),
        and how it moves (odometry's velocity; else the velocity the model planned)."""
        pose = self._pose
        if pose is None:
            return
        here = np.clip(self.grid.to_unit((pose.x, pose.y)), 0.0, 1.0)
        moving = self._state[2:] if pose.velocity is None else np.asarray(pose.velocity)
        if pose.velocity is not None:
            moving = moving / self._speed
        self._state = np.concatenate([here, moving])

    def _step_of(self, pose: rm.Pose) -> int:
        return round(pose.stamp_ns / (self.options.step * 1e9))

    async def sense(self, t: int) -> float | None:
        if self._pose is None:  # the robot's first report (it may still be starting)
            if self.options.sync == "step":
                first, ready = self._paired, lambda: self._pose.stamp_ns in self._by_time
            else:
                first, ready = (lambda: self._reading), lambda: self._reading is not None
            if not await self._until(
                lambda: self._pose is not None and ready(), max(self.timeout, FIRST_POSE_S)
            ):
                self.stale += 1
                return None
            self._steps = self._step_of(self._pose)
            self._sensed = self._readings
            self._take_pose()
            return first()
        if self.options.sync == "step":
            return self._paired()  # the step's reading, waited for with its pose (move)
        fresh = await self._until(lambda: self._readings > self._sensed, self.timeout)
        self._sensed = self._readings
        self._take_pose()
        if not fresh:
            self.stale += 1
            return None
        return self._reading

    async def move(self, u: np.ndarray, target: np.ndarray | None) -> bool:
        nxt = self.dynamics.confine(self.dynamics.step(self._state, u))
        if not np.all(np.isfinite(nxt)):
            return False
        self._command(nxt, target)
        if self.options.sync == "latest" or self._steps is None:
            self._state = nxt  # the plan, until the robot reports
            return True
        self._steps += 1
        sent = time.perf_counter()
        due = self._steps

        def reported() -> bool:
            return self._step_of(self._pose) >= due and self._pose.stamp_ns in self._by_time

        if await self._until(reported, self.timeout):
            self.latency_ms.append(1e3 * (time.perf_counter() - sent))
        else:
            self.stale += 1
        self._take_pose()
        return True

    def _command(self, nxt: np.ndarray, target: np.ndarray | None) -> None:
        """Publish the velocity the model's step leads to, and the goal (the brain's target,
        else where the step leads)."""
        o = self.options
        ns = self._stamp()
        world = nxt[2:] * self._speed
        yaw = 0.0 if self._pose is None else self._pose.yaw
        if self._cmd_vel is not None:
            c, s = math.cos(yaw), math.sin(yaw)
            if o.drive == "holonomic":
                fwd, left, turn = c * world[0] + s * world[1], -s * world[0] + c * world[1], 0.0
            elif not world.any():  # stopped: no heading to turn to
                fwd = left = turn = 0.0
            else:
                err = math.atan2(world[1], world[0]) - yaw
                err = math.atan2(math.sin(err), math.cos(err))
                fwd = max(0.0, math.hypot(*world) * math.cos(err))
                left, turn = 0.0, err / o.step
            command = rm.velocity(o.cmd_vel_type, fwd, left, turn, ns, o.frame)
            self._cmd_vel.put(o.cmd_vel_type, command)
        if self._goal is not None:
            goal = self.grid.from_unit(nxt[:2]) if target is None else np.asarray(target)
            self._goal.put(rm.POSE_STAMPED, rm.pose_stamped(goal[0], goal[1], yaw, ns, o.frame))

    def _stamp(self) -> int:
        """The commands' time: the robot's step in step mode, else the wall clock."""
        if self.options.sync == "step" and self._steps is not None:
            return round((self._steps + 1) * self.options.step * 1e9)
        return time.time_ns()

    def hold(self) -> None:
        """Stop where it is: the model's velocity zeroed, and a robot on its own clock told
        to stop (in step mode a robot sent nothing does not move)."""
        self._state = np.concatenate([self._state[:2], np.zeros(2)])
        if self.options.sync == "latest":
            self._command(self._state, None)

    async def detect(self, t: int) -> tuple[int, tuple[float, float]] | None:
        return await self.field.detect(t, tuple(self.grid.from_unit(self._state[:2])))

    async def confirm(
        self, t: int, ids: Sequence[int], positions: Sequence[tuple[float, float]]
    ) -> Mapping | None:
        return await self.field.confirm(t, ids, positions)

    def summary(self) -> str:
        """One line on the ROS side: what was dropped, and what a step cost."""
        c = self.node.counts
        line = (
            f"ros2 body: {c.published} messages published, {c.received} received; dropped "
            f"{c.no_attachment} without an attachment, {c.undecodable} undecodable and "
            f"{self.dropped} not finite; {self.stale} iterations without a fresh report"
        )
        if self.latency_ms:
            median, p95 = np.percentile(self.latency_ms, [50, 95])
            line += f"; command to pose {median:.2f} ms median, {p95:.2f} ms p95"
        return line

    def close(self) -> None:
        self.node.close()
        self.node.session.close()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("ros2 body (a ROS 2 robot over rmw_zenoh's wire format)")
    # fmt: off
    for name, kind, default, metavar, what in (
        ("pose", rm.POSE_TYPES, "odom", "TOPIC", "the robot's pose"),
        ("reading", rm.READING_TYPES, "gas", "TOPIC", "its concentration reading"),
        ("cmd-vel", rm.VELOCITY_TYPES, "cmd_vel", "TOPIC", "the velocity it is sent"),
        ("goal", None, "goal_pose", "TOPIC", "the goal it is sent (a PoseStamped)"),
    ):
        g.add_argument(f"--ros-{name}", type=opts.topic, default=default, metavar=metavar,
                       help=f"{what}: a topic in the namespace (default {default})")
        if kind:
            g.add_argument(f"--ros-{name}-type", choices=kind, default=kind[0], metavar="TYPE",
                           help=f"its type: {', '.join(kind)} (default {kind[0]})")
    g.add_argument("--ros-connect", action="append", default=[], metavar="ENDPOINT",
                   help="the robot's ROS 2 router: its rmw_zenohd, or a dias-ros2-robot "
                   f"(repeatable; default {DEFAULT_ROUTER})")
    opts.add_domain_argument(g)
    g.add_argument("--ros-namespace", type=opts.namespace, default="/robot_{id}", metavar="NS",
                   help="the robot's namespace; {id} is the robot's id (default /robot_{id})")
    g.add_argument("--ros-command", choices=("velocity", "goal", "both"), default="both",
                   help="what the robot is sent each iteration (default both)")
    g.add_argument("--ros-drive", choices=("holonomic", "unicycle"), default="holonomic",
                   help="how a velocity is sent: holonomic (x and y in the robot's frame) or "
                   "unicycle (forward speed and turn rate: a differential drive)")
    g.add_argument("--ros-sync", choices=("step", "latest"), default="step",
                   help="step: each command is one step of the robot, and the body waits for "
                   "the pose it leads to (dias-ros2-robot --clock step); latest: the robot runs "
                   "on its own clock, and the body takes its latest pose and a fresh reading "
                   "(a real robot; set --period) (default step)")
    g.add_argument("--ros-step", type=number(1e-3, 3600), default=1.0, metavar="SECONDS",
                   help="the robot's time per iteration, which turns the model's step into m/s "
                   "(default 1)")
    g.add_argument("--ros-frame", default="map", metavar="FRAME",
                   help="the frame of poses and goals: the scenario's map, in metres")
    # fmt: on


def options_of(args: argparse.Namespace, robot_id: int) -> Options:
    """The parsed --ros-* options (the namespace with the robot's id in it)."""
    given = {f.name: getattr(args, f"ros_{f.name}") for f in fields(Options)}
    return Options(**{**given, "namespace": given["namespace"].format(id=robot_id)})


def ros_session(args: argparse.Namespace, robot_id: int, options: Options):
    """The robot's ROS 2 session: a client of the robot's router (rmw_zenohd, or a
    dias-ros2-robot), which routes its topics to every ROS 2 node there (a peer that
    listens nowhere would reach only those it connects to); with the robot's certificate,
    and only its own topics allowed, when the run is secure."""
    from swarm.net.pki import robot_identity

    connect = args.ros_connect or [DEFAULT_ROUTER]
    cfg = make_config(
        (), connect, None, certs=args.certs, identity=robot_identity(robot_id), run=args.run,
        ros=(options.domain, options.namespace), mode="client",
    )  # fmt: skip
    return open_session(cfg)


def open_body(
    args: argparse.Namespace,
    robot_id: int,
    start: tuple[float, float],
    grid: Grid,
    transport: Transport,
    settings: Settings,
) -> Ros2Body:
    options = options_of(args, robot_id)
    if options.command == "goal" and options.sync == "step":
        raise ValueError(
            "--ros-command goal needs --ros-sync latest (a step-clocked robot steps on each "
            "velocity command)"
        )
    if options.sync == "latest" and settings.confirm == "field":
        raise ValueError(
            "--ros-sync latest needs -p confirm=measured: a robot on its own clock measures "
            "at its own steps, not at the swarm's iterations, so the field cannot place a "
            "detection at an iteration"
        )
    session = ros_session(args, robot_id, options)
    node = RosNode(session, options.domain, "dias_agent", options.namespace)
    return Ros2Body(
        robot_id, start, grid, node, FieldLink(robot_id, transport, settings.timeout), options,
        settings.timeout,
    )  # fmt: skip
