"""How a simulated ROS 2 robot moves and senses (``dias-ros2-robot``): one step of a control
period ``dt`` at a time.

Both robots move, during a period, at the velocity they had at its start, and reach the
commanded one (within their limits) by its end: with no limits, the holonomic robot is the
authors' double integrator in metres (explicit Euler), so a run on it is the simulation's.
The map's edge is a wall: a robot is kept on the map, its outward motion stopped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Limits:
    """Speed (m/s), acceleration (m/s^2), turn rate (rad/s) and turn acceleration (rad/s^2);
    0 means none."""

    speed: float = 0.0
    accel: float = 0.0
    turn: float = 0.0
    turn_accel: float = 0.0


def _toward(value: float, goal: float, most: float) -> float:
    """``goal``, or ``value`` moved at most ``most`` towards it (0: no bound)."""
    if most <= 0:
        return goal
    return value + min(max(goal - value, -most), most)


def _cap(value: float, most: float) -> float:
    return value if most <= 0 else min(max(value, -most), most)


@dataclass
class RobotState:
    """Where a robot is (metres, radians) and how it moves: its velocity in the world frame
    (m/s) and its turn rate (rad/s)."""

    x: float
    y: float
    yaw: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    turn: float = 0.0

    def speed_in_own_frame(self) -> tuple[float, float]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return c * self.vx + s * self.vy, -s * self.vx + c * self.vy


class Robot:
    """A ``kinematics`` robot (``holonomic`` or ``unicycle``) on the map ``bounds``."""

    def __init__(
        self,
        kinematics: str,
        start: tuple[float, float],
        bounds: tuple[tuple[float, float], tuple[float, float]],
        limits: Limits = Limits(),
    ) -> None:
        if kinematics not in ("holonomic", "unicycle"):
            raise ValueError(f"kinematics must be holonomic or unicycle, not {kinematics!r}")
        self.kinematics = kinematics
        self.bounds = bounds
        self.limits = limits
        self.state = RobotState(float(start[0]), float(start[1]))

    def step(self, dt: float, forward: float, left: float, turn: float) -> RobotState:
        """One period ``dt`` under the command (``forward``, ``left``: m/s in the robot's
        frame, ``turn``: rad/s; a unicycle ignores ``left``)."""
        s, lim = self.state, self.limits
        x, y = s.x + dt * s.vx, s.y + dt * s.vy
        yaw = s.yaw + dt * s.turn
        yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        if self.kinematics == "holonomic":
            c, n = math.cos(s.yaw), math.sin(s.yaw)
            goal = np.array([c * forward - n * left, n * forward + c * left])
            now = np.array([s.vx, s.vy])
            change = goal - now
            most = lim.accel * dt
            if most > 0 and np.hypot(*change) > most:
                change *= most / np.hypot(*change)
            v = now + change
            if lim.speed > 0 and np.hypot(*v) > lim.speed:
                v *= lim.speed / np.hypot(*v)
            vx, vy = float(v[0]), float(v[1])
            new_turn = _cap(_toward(s.turn, turn, lim.turn_accel * dt), lim.turn)
        else:
            ahead, _ = s.speed_in_own_frame()
            ahead = _cap(_toward(ahead, forward, lim.accel * dt), lim.speed)
            new_turn = _cap(_toward(s.turn, turn, lim.turn_accel * dt), lim.turn)
            vx, vy = ahead * math.cos(yaw), ahead * math.sin(yaw)
        (x0, x1), (y0, y1) = self.bounds
        if not x0 <= x <= x1:  # at the wall: stopped across it (a unicycle: stopped)
            x, vx = min(max(x, x0), x1), 0.0
            vy = vy if self.kinematics == "holonomic" else 0.0
        if not y0 <= y <= y1:
            y, vy = min(max(y, y0), y1), 0.0
            vx = vx if self.kinematics == "holonomic" else 0.0
        self.state = RobotState(x, y, yaw, vx, vy, new_turn)
        return self.state


class LaggedSensor:
    """A sensor that settles towards the concentration with time constant ``lag`` seconds
    (0: none), exactly discretised over each period: y += (1 - exp(-dt/lag)) (c - y)."""

    def __init__(self, lag: float) -> None:
        if not (math.isfinite(lag) and lag >= 0):
            raise ValueError(f"a sensor lag is finite and >= 0, not {lag}")
        self.lag = lag
        self.value: float | None = None

    def read(self, concentration: float, dt: float) -> float:
        if self.value is None or self.lag == 0:
            self.value = concentration
        else:
            self.value += (1.0 - math.exp(-dt / self.lag)) * (concentration - self.value)
        return self.value
