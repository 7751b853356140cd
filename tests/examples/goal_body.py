"""A body outside the package tree, for tests/test_agent/test_body.py: a robot that takes
goals, not controls.  Each step it moves at most 0.02 of the map straight to the brain's
target; where there is none it follows the control, as the simulated robot does.  It
senses through the field server, as the simulated robot does.

    dias-agent --body goal_body ...   (with tests/examples on PYTHONPATH)
"""

from __future__ import annotations

import numpy as np

from agent.bodies.sim import SimBody, add_arguments  # no options of its own

__all__ = ["GoalFollower", "add_arguments", "open_body"]


class GoalFollower(SimBody):
    async def move(self, u, target) -> bool:
        if target is None:
            return await super().move(u, target)
        here = self._state[:2]
        step = self.grid.to_unit(target) - here
        step *= min(1.0, 0.02 / max(float(np.hypot(*step)), 1e-12))
        self._state = np.concatenate([here + step, step])
        return True


def open_body(args, robot_id, start, grid, transport, settings) -> GoalFollower:
    return GoalFollower(robot_id, start, grid, transport, settings.timeout)
