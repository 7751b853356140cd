"""fieldsim.kinematics, the simulated ROS 2 robot's motion and sensor, each against an
independent reference: the authors' double integrator, the limits it states, and the
closed-form step response of a first-order lag."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from agent.control.dynamics import DoubleIntegrator
from fieldsim.kinematics import LaggedSensor, Limits, Robot

MAP = ((0.0, 10.0), (0.0, 10.0))


def test_a_holonomic_robot_without_limits_is_the_double_integrator_in_metres() -> None:
    """Commanded the velocity the model's step leads to, it goes where the model goes."""
    di, step_s = DoubleIntegrator(), 1.0
    speed = di.dt * di.velocity_gain * 10.0 / step_s  # m/s per unit velocity
    rng = np.random.default_rng(3)
    state = np.array([0.3, 0.6, 0.0, 0.0])
    robot = Robot("holonomic", (3.0, 6.0), MAP)
    for _ in range(50):
        state = di.confine(di.step(state, rng.uniform(-1, 1, 2)))
        robot.step(step_s, *(state[2:] * speed), 0.0)
        s = robot.state
        np.testing.assert_allclose([s.x, s.y], state[:2] * 10.0, rtol=0, atol=1e-12)
        np.testing.assert_allclose([s.vx, s.vy], state[2:] * speed, rtol=0, atol=1e-12)


def test_a_differential_drive_keeps_its_limits_and_drives_where_it_faces() -> None:
    limits = Limits(speed=0.2, accel=0.5, turn=2.0)
    robot = Robot("unicycle", (5.0, 5.0), MAP, limits)
    speeds, turns = [], []
    for k in range(40):
        before = robot.state
        after = robot.step(0.5, 3.0, 1.0, 5.0 * (-1) ** k)  # asks for far too much
        ahead = math.hypot(after.vx, after.vy)
        speeds.append(ahead)
        turns.append(after.turn)
        # it moves along its heading only (no sideways motion): the step is the old
        # velocity, which pointed where it faced
        move = np.array([after.x - before.x, after.y - before.y])
        facing = np.array([math.cos(before.yaw), math.sin(before.yaw)])
        assert abs(facing[0] * move[1] - facing[1] * move[0]) < 1e-12
    assert max(speeds) == pytest.approx(0.2) and max(abs(t) for t in turns) == 2.0
    assert all(b - a <= 0.5 * 0.5 + 1e-12 for a, b in itertools.pairwise(speeds))


def test_a_robot_at_the_wall_stops_across_it() -> None:
    robot = Robot("holonomic", (9.9, 5.0), MAP)
    robot.step(1.0, 1.0, 0.0, 0.0)  # now moving at 1 m/s towards the wall
    s = robot.step(1.0, 1.0, 0.0, 0.0)
    assert s.x == 10.0 and s.vx == 0.0


def test_the_lagged_sensor_follows_a_step_as_a_first_order_lag() -> None:
    """Reading 0, then a concentration of 1: after t seconds it reads 1 - exp(-t / lag)."""
    sensor = LaggedSensor(lag=2.0)
    sensor.read(0.0, 0.5)
    values = [sensor.read(1.0, 0.5) for _ in range(20)]
    for k, v in enumerate(values, start=1):
        assert v == pytest.approx(1.0 - math.exp(-0.5 * k / 2.0), rel=1e-12)
    assert LaggedSensor(0.0).read(0.7, 1.0) == 0.7
    with pytest.raises(ValueError):
        LaggedSensor(math.nan)
