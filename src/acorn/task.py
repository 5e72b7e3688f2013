"""The episode every part of the stack agrees on, named once: tasks, camera frame, step limit.

Light on purpose (no mujoco, no gym-aloha): CLI parsers, run configurations and node parameter
tables import it for their defaults. The joint names are gym-aloha's, checked against it in
``tests/sim/test_constants.py`` through :mod:`acorn.sim.constants`, which re-exports them.
"""

from __future__ import annotations

from typing import Final

#: The top camera's frame [px] (gym-aloha renders 480x640): what the sim publishes, the dataset
#: stores and the policy down-samples.
IMAGE_HEIGHT: Final[int] = 480
IMAGE_WIDTH: Final[int] = 640
IMAGE_SIZE: Final[tuple[int, int]] = (IMAGE_HEIGHT, IMAGE_WIDTH)
#: Control steps per episode (ACT's limit for both scripted ALOHA tasks: 8 s at 50 Hz).
EPISODE_STEPS: Final[int] = 400

#: The ALOHA simulation tasks (ACT's and gym-aloha's two): the cube handed from the right arm to
#: the left, and the bimanual peg insertion (right arm picks the peg, left the socket, they meet).
TASK_NAMES: Final[tuple[str, ...]] = ("transfer_cube", "insertion")
#: The task a run, a dataset or a bag is about when nothing names one.
DEFAULT_TASK: Final[str] = "transfer_cube"

#: The 14 command / observation entries in gym-aloha's order. Arm joints are absolute joint
#: positions [rad]; the two grippers are normalised finger positions (0 closed, 1 open).
JOINT_NAMES: Final[tuple[str, ...]] = (
    "left_arm_waist",
    "left_arm_shoulder",
    "left_arm_elbow",
    "left_arm_forearm_roll",
    "left_arm_wrist_angle",
    "left_arm_wrist_rotate",
    "left_arm_gripper",
    "right_arm_waist",
    "right_arm_shoulder",
    "right_arm_elbow",
    "right_arm_forearm_roll",
    "right_arm_wrist_angle",
    "right_arm_wrist_rotate",
    "right_arm_gripper",
)
ACTION_DIM: Final[int] = len(JOINT_NAMES)
