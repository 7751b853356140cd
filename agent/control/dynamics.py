"""Robot motion model: the DIAS authors' discrete double integrator.

The model is the one used in the authors' experiments, expressed in unit-map
coordinates (their 10 m map divided by 10, so positions live in [0, 1]^2).
State ``s = (px, py, vx, vy)``; one Euler step of length ``dt`` is

    p <- p + dt * velocity_gain * v      (uses the OLD velocity)
    v <- v + dt * u

with the control bounded by ``||u||_2 <= u_max``. Velocity is not capped by
default, matching the authors' model; ``top_step`` caps it in metres, a body's
top speed. Every bound but that one is in unit-map units, so on a map of side L
the uncapped robot moves L/10 times as far as on the paper's 10 m map
(docs/scaling.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DoubleIntegrator:
    """Discrete double integrator ``s_next = A s + B u`` with a 2-norm input bound."""

    dt: float = 0.1
    velocity_gain: float = 0.8
    u_max: float = 1.0
    top_step: float = math.inf  # the longest step, metres (on a map of ``lengths``)
    lengths: tuple[float, float] = (10.0, 10.0)  # the map's sides, metres

    @classmethod
    def on_map(cls, extent: np.ndarray, top_step: float | None) -> DoubleIntegrator:
        """The authors' model, with no step longer than ``top_step`` metres (None: uncapped)
        on a map of sides ``extent``."""
        if top_step is None:
            return cls()
        return cls(top_step=top_step, lengths=(float(extent[0]), float(extent[1])))

    @property
    def A(self) -> np.ndarray:
        """State matrix; position integrates the old velocity scaled by the gain."""
        a = np.eye(4)
        a[0, 2] = a[1, 3] = self.dt * self.velocity_gain
        return a

    @property
    def B(self) -> np.ndarray:
        """Input matrix; the control only enters the velocity within one step."""
        b = np.zeros((4, 2))
        b[2, 0] = b[3, 1] = self.dt
        return b

    def clip_control(self, u: np.ndarray) -> np.ndarray:
        """Project ``u`` onto the disk ``||u||_2 <= u_max`` by radial rescaling.

        The authors rescaled ``u`` to unit norm whenever any component exceeded
        1 (an infinity-norm trigger); we clip on the 2-norm because that is what
        the stated bound ``||u|| <= u_max`` says, and it leaves feasible inputs
        untouched.
        """
        u = np.array(u, dtype=float).reshape(2)
        norm = float(np.hypot(u[0], u[1]))
        if norm > self.u_max:
            u = u * (self.u_max / norm)
        return u

    def step(self, state: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Advance one step after clipping ``u``.

        Written elementwise (not ``A @ s + B @ u``) so the result is bit-exact and
        independent of the BLAS in use; ``A``/``B`` describe the same map.
        """
        s = np.asarray(state, dtype=float).reshape(4)
        u = self.clip_control(u)
        p = s[:2]
        v = s[2:]
        p_next = p + self.dt * self.velocity_gain * v
        v_next = v + self.dt * u
        if self.top_step < math.inf:
            scale = self.dt * self.velocity_gain
            metres = scale * float(
                np.hypot(self.lengths[0] * v_next[0], self.lengths[1] * v_next[1])
            )
            if metres > self.top_step:
                v_next = v_next * (self.top_step / metres)
        return np.concatenate((p_next, v_next))

    @staticmethod
    def confine(state: np.ndarray) -> np.ndarray:
        """Keep the robot on the unit map: clip the position, stop outward motion.

        The map's edge is a wall for a real robot.  The ergodic barrier is soft,
        so without this a fast robot can end a step a few millimetres outside,
        where the field (which only answers for points on the map) cannot
        sample it.
        """
        s = np.array(state, dtype=float).reshape(4)
        for axis in (0, 1):
            if s[axis] < 0.0 or s[axis] > 1.0:
                s[axis] = min(max(s[axis], 0.0), 1.0)
                s[2 + axis] = 0.0
        return s

    def rollout(self, state: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """States after each control, shape ``(H, 4)``; the initial state is excluded."""
        controls = np.asarray(controls, dtype=float).reshape(-1, 2)
        out = np.empty((controls.shape[0], 4))
        s = np.asarray(state, dtype=float).reshape(4)
        for k, u in enumerate(controls):
            s = self.step(s, u)
            out[k] = s
        return out
