"""The forward kinematics the robot-mode monitor computes AM-E from equals the sim's own positions."""

from __future__ import annotations

import numpy as np
import pytest

from acorn.expert import plan_episode
from acorn.sim import AlohaSim, SimConfig
from acorn.sim.kinematics import EndEffectors


@pytest.mark.parametrize("task", ["transfer_cube", "insertion"])
def test_end_effectors_from_joint_positions_are_the_sims_over_a_scripted_episode(task: str) -> None:
    sim = AlohaSim(SimConfig(task=task, render_images=False))
    observation = sim.reset(3)
    ends = EndEffectors(task)
    worst = 0.0
    for action in plan_episode(3, task=task).actions[:200]:
        worst = max(worst, float(np.abs(ends.positions(observation.qpos) - observation.ee_positions).max()))
        observation = sim.step(action).observation
    assert worst == 0.0
    sim.close()
