"""``dias-ros2-robot --id N``: a simulated ROS 2 robot that speaks rmw_zenoh's wire format,
for trying dias's ``ros2`` body (``dias-agent --body ros2``) before real robots.

Under its namespace (default ``/robot_<id>``) the node ``dias_robot`` takes velocity
commands on ``cmd_vel`` (``geometry_msgs/Twist``, in its own frame) and publishes its
concentration reading on ``gas`` (``std_msgs/Float64``), then its pose on ``odom``
(``nav_msgs/Odometry``), each step.  Its kinematics are holonomic (with no limits, the
authors' double integrator in metres) or a differential drive with speed and acceleration
limits (:mod:`fieldsim.kinematics`); its gas sensor reads the ground truth from
``dias-fieldsim`` (a ``measure`` request as robot N, at its position and step, so the field
sees where the robot is, as it sees a simulated robot), with optional extra noise and a
first-order lag.

``--clock step`` steps once per command (a run is then as reproducible as the
simulation); ``--clock wall`` steps every ``--step`` seconds on the latest command, as a
real robot does.  It runs until SIGINT or SIGTERM.
"""

from __future__ import annotations

import argparse
import math
import queue
import signal
import sys
import textwrap
import threading
import time

import numpy as np

from fieldsim.cli_args import OneLineParser, add_scenario_arguments, load_scenario
from fieldsim.kinematics import LaggedSensor, Limits, Robot
from fieldsim.scenario import Scenario, ScenarioError
from swarm.cliutil import add_config_argument, number, option_value, run_tool
from swarm.net.pki import robot_identity
from swarm.net.zsession import (
    ENCODING,
    ZenohSetupError,
    add_zenoh_arguments,
    config_from_args,
    open_session,
)
from swarm.ros2 import messages as rm
from swarm.ros2.node import RosNode
from swarm.ros2.options import add_domain_argument, namespace, topic
from swarm.runfile import RunFileError
from swarm.wire import keys
from swarm.wire.codec import InvalidMessage, decode, encode
from swarm.wire.messages import MEASURE, REPLY_OF, Message

PROG = "dias-ros2-robot"
REPEAT_S = 0.2
"""Before its first command, a step-clocked robot repeats its first report this often (a
body that subscribes late still hears where the robot starts)."""
MAX_COMMAND = 1e3
"""The largest speed (m/s) or turn rate (rad/s) a command may ask for; beyond it (or not
finite) it is dropped: one absurd command must not make the robot's state overflow."""
MAX_COMMANDS = 64
"""Commands waiting to be stepped; more are dropped (and counted)."""


class FieldSensor:
    """The field's value where the robot is, asked as robot ``robot_id`` of run ``run``
    (a blocking query: the robot's loop is a plain thread)."""

    def __init__(self, session, run: str, robot_id: int, scenario: Scenario, timeout: float):
        self.session = session
        self.key = keys.field_query(run, MEASURE, robot_id)
        self.id = robot_id
        self.n = scenario.n_robots
        self.bounds = scenario.map
        self.timeout = timeout
        self.unanswered = 0

    def measure(self, where: tuple[float, float], step: int) -> float | None:
        ask = Message(MEASURE, self.id, step, body={"position": where})
        replies = self.session.get(
            self.key, payload=encode(ask, n_robots=self.n), encoding=ENCODING,
            timeout=self.timeout,
        )  # fmt: skip
        for reply in replies:
            if reply.ok is None:
                continue
            try:
                got = decode(reply.ok.payload.to_bytes(), bounds=self.bounds, n_robots=self.n)
            except InvalidMessage:
                continue
            if got.kind == REPLY_OF[MEASURE] and got.to == self.id and got.t == step:
                return got.body["value"]
        self.unanswered += 1
        return None


class SimulatedRobot:
    """Robot ``robot_id`` of ``scenario``: its motion, its sensor and its ROS 2 node."""

    def __init__(self, args: argparse.Namespace, scenario: Scenario, node: RosNode) -> None:
        self.id = args.id
        self.step_s = args.step
        self.clock = args.clock
        self.field = FieldSensor(node.session, args.run, args.id, scenario, args.field_timeout)
        self.seed = args.seed
        self.extra_noise = args.sensor_noise
        limits = Limits(args.max_speed, args.max_accel, args.max_turn, args.max_turn_accel)
        self.robot = Robot(args.kinematics, scenario.robot_starts[self.id], scenario.map, limits)
        self.sensor = LaggedSensor(args.sensor_lag)
        self.node = node
        self.frame = args.frame
        self.commands: queue.Queue = queue.Queue(MAX_COMMANDS)
        self.dropped = 0  # commands beyond MAX_COMMAND, or that came while too many waited
        self.steps = 0
        self._gas = node.publisher(args.reading, rm.FLOAT64)
        self._odom = node.publisher(args.pose, rm.ODOMETRY)
        node.subscribe(args.cmd_vel, rm.TWIST, self._on_command)
        self._report: tuple | None = None

    def _on_command(self, message, _when: int) -> None:
        """On Zenoh's thread: queue the command (nothing else runs here)."""
        command = rm.read_velocity(rm.TWIST, message)
        if not all(abs(c) <= MAX_COMMAND for c in command):  # NaN fails too
            self.dropped += 1
            return
        try:
            self.commands.put_nowait(command)
        except queue.Full:
            self.dropped += 1

    def _sense(self) -> float:
        """The lagged, noisy reading of the field here (NaN, which a body takes for no
        reading, when the field refused or did not answer)."""
        s = self.robot.state
        value = self.field.measure((s.x, s.y), self.steps)
        if value is None:
            return math.nan
        if self.extra_noise > 0:
            rng = np.random.default_rng([self.seed, self.id, self.steps, 1])
            value += float(rng.normal(0.0, self.extra_noise))
        return self.sensor.read(value, self.step_s)

    def report(self) -> None:
        """Measure here, then publish the reading and the pose."""
        s = self.robot.state
        ns = round(self.steps * self.step_s * 1e9) if self.clock == "step" else time.time_ns()
        pose = rm.Pose(s.x, s.y, s.yaw, stamp_ns=ns)
        self._report = (
            rm.scalar(rm.FLOAT64, self._sense()),
            rm.odometry(pose, s.speed_in_own_frame(), s.turn, self.frame, "base_link"),
            ns,
        )
        self.publish()

    def publish(self) -> None:
        """The last report again: both samples carry its time as their source time, so a
        body pairs the reading (a Float64 has no stamp) with the pose of the same step."""
        reading, odometry, ns = self._report
        self._gas.put(rm.FLOAT64, reading, ns)
        self._odom.put(rm.ODOMETRY, odometry, ns)

    def step(self, command: tuple[float, float, float]) -> None:
        self.robot.step(self.step_s, *command)
        self.steps += 1
        self.report()

    def run(self, stop: threading.Event) -> None:
        self.report()
        if self.clock == "step":
            while not stop.is_set():
                try:
                    command = self.commands.get(timeout=REPEAT_S)
                except queue.Empty:
                    if self.steps == 0:
                        self.publish()  # not commanded yet: say again where it starts
                    continue
                self.step(command)
            return
        command = (0.0, 0.0, 0.0)
        due = time.monotonic()
        while not stop.is_set():
            due += self.step_s
            stop.wait(max(0.0, due - time.monotonic()))
            while not self.commands.empty():
                command = self.commands.get_nowait()
            self.step(command)


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description=textwrap.fill(
            "A simulated ROS 2 robot in rmw_zenoh's wire format: it takes velocity commands, "
            "and publishes its gas reading and odometry, sensing the scenario's ground truth. "
            "Drive it with dias-agent --body ros2 --ros-connect ENDPOINT; deploy/local.sh "
            "--body ros2 starts one per robot.",
            78,
        ),
        epilog="example: dias-ros2-robot --id 0 --set paper3 --trial 0 "
        "--run demo --connect tcp/127.0.0.1:7447 --listen tcp/127.0.0.1:7460 "
        "--kinematics unicycle --max-speed 0.2 --sensor-lag 2",
    )
    p.add_argument("--id", type=int, required=True, metavar="N", help="the robot's id")
    add_config_argument(p, "the run, scenario and this robot's [[ros2_robot]] options")
    add_scenario_arguments(p)
    add_zenoh_arguments(
        p, title="network (--listen: where the body connects; --run: whose field)", mode=False
    )
    net = p.add_argument_group("as a ROS 2 router")
    net.add_argument(
        "--field-timeout",
        type=number(0, 3600, above=True),
        default=5.0,
        metavar="SECONDS",
        help="how long a reading may take (default 5)",
    )
    net.add_argument(
        "--mode",
        choices=("router", "peer"),
        default="router",
        help="router: like rmw_zenohd on a robot, it routes for the ROS 2 nodes that connect "
        "to it (the body, ros2 CLI, rviz2) (default router)",
    )
    ros = p.add_argument_group("ROS 2 names")
    add_domain_argument(ros)
    ros.add_argument(
        "--ros-namespace",
        type=namespace,
        default="/robot_{id}",
        metavar="NS",
        help="the robot's namespace; {id} is its id (default /robot_{id})",
    )
    for flag, default, what in (
        ("--pose", "odom", "odometry"),
        ("--reading", "gas", "the reading"),
        ("--cmd-vel", "cmd_vel", "velocity commands"),
    ):
        ros.add_argument(flag, type=topic, default=default, metavar="TOPIC",
                         help=f"{what}, in the namespace (default {default})")  # fmt: skip
    ros.add_argument("--frame", default="map", metavar="FRAME", help="pose frame (default map)")
    body = p.add_argument_group("robot")
    body.add_argument(
        "--kinematics",
        choices=("holonomic", "unicycle"),
        default="holonomic",
        help="holonomic, or unicycle (a differential drive) (default holonomic)",
    )
    for name, unit, what in (
        ("speed", "M/S", "speed"),
        ("accel", "M/S2", "acceleration"),
        ("turn", "RAD/S", "turn rate"),
        ("turn-accel", "RAD/S2", "turn acceleration"),
    ):
        body.add_argument(
            f"--max-{name}",
            type=number(0, 1e6),
            default=0.0,
            metavar=unit,
            help=f"the robot's largest {what} (default 0: no limit)",
        )
    body.add_argument(
        "--sensor-lag",
        type=number(0, 1e6),
        default=0.0,
        metavar="SECONDS",
        help="the gas sensor's time constant (default 0: none)",
    )
    body.add_argument(
        "--sensor-noise",
        type=number(0, 1e3),
        default=0.0,
        metavar="STD",
        help="noise added to the field's own (default 0)",
    )
    body.add_argument(
        "--clock",
        choices=("step", "wall"),
        default="step",
        help="step once per command, or every --step seconds (default step)",
    )
    body.add_argument(
        "--step",
        type=number(1e-3, 3600),
        default=1.0,
        metavar="SECONDS",
        help="the control period: robot time per step (default 1)",
    )
    body.add_argument("--quiet", action="store_true", help="no log lines on stderr")
    body.add_argument(
        "--check",
        action="store_true",
        help="check every option and exit: 0 if it would start, 2 if not",
    )
    return p


def serve(args: argparse.Namespace) -> int:
    scenario = load_scenario(args)
    if not 0 <= args.id < scenario.n_robots:
        raise ValueError(f"--id {args.id} is out of range for {scenario.n_robots} robots")
    ns = args.ros_namespace.format(id=args.id)
    cfg = config_from_args(args, robot_identity(args.id), ros=(args.ros_domain, ns), mode=args.mode)
    if args.check:
        return 0
    session = open_session(cfg)
    stop = threading.Event()
    caught: list[int] = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda s, _f: (caught.append(s), stop.set()))
    node = RosNode(session, args.ros_domain, "dias_robot", ns)
    try:
        robot = SimulatedRobot(args, scenario, node)
        if not args.quiet:
            print(
                f"{PROG} {args.id}: {args.kinematics} robot in {ns}, listening on "
                f"{' '.join(args.listen) or 'nothing'}",
                file=sys.stderr,
            )
        robot.run(stop)
        if not args.quiet:
            print(
                f"{PROG} {args.id}: stopped after {robot.steps} steps; "
                f"{robot.field.unanswered} readings unanswered; dropped "
                f"{robot.dropped} commands, {node.counts.no_attachment} samples without an "
                f"attachment and {node.counts.undecodable} undecodable",
                file=sys.stderr,
            )
    finally:
        node.close()
        session.close()
    return 0


def _from_file(rf, argv: list[str]) -> list[str]:
    text = option_value(argv, "--id")
    if text is None or not text.isdigit():
        raise RunFileError("with --config, --id N says which [[ros2_robot]] of the file this is")
    return rf.for_ros2_robot(int(text))


def main(argv: list[str] | None = None) -> int:
    return run_tool(
        PROG,
        build_parser(),
        argv,
        serve,
        bad_input=(ScenarioError, ZenohSetupError, ValueError),
        config=_from_file,
    )


if __name__ == "__main__":
    raise SystemExit(main())
