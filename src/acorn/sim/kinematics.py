"""End-effector positions from joint positions: the forward kinematics of gym-aloha's model.

On a robot no simulator reports where the grippers are; the safety monitor's AM-E needs them.
:class:`EndEffectors` puts a 14-D joint vector (the policy's order: the two arms' six joints, the
grippers ignored, as ``gripper_link`` sits before the fingers) into the task's MuJoCo model and
reads the two ``gripper_link`` bodies' world positions (what the sim's EE_POSES carry). A real
ALOHA has the same ViperX 300 s arms in the same layout, so the positions are the model's estimate
of the real ones (calibration offsets not included).
"""

from __future__ import annotations

import mujoco
import numpy as np

from acorn.sim.constants import EE_BODIES, START_ARM_POSE
from acorn.sim.tasks import task_spec
from acorn.task import DEFAULT_TASK


class EndEffectors:
    """``positions(joints (14,)) -> (2, 3)`` [left, right] ``gripper_link`` world positions [m]."""

    def __init__(self, task: str = DEFAULT_TASK) -> None:
        self.model = mujoco.MjModel.from_xml_path(str(task_spec(task).joint_model_xml))
        self.data = mujoco.MjData(self.model)
        self.data.qpos[:16] = START_ARM_POSE
        self._bodies = np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name) for name in EE_BODIES])

    def positions(self, joints: np.ndarray) -> np.ndarray:
        values = np.asarray(joints, dtype=np.float64)
        self.data.qpos[0:6] = values[0:6]
        self.data.qpos[8:14] = values[7:13]
        mujoco.mj_kinematics(self.model, self.data)
        return np.array(self.data.xpos[self._bodies], dtype=np.float64)
