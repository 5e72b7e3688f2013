"""MuJoCo ALOHA transfer cube and insertion on the plain mujoco API (gym-aloha's assets, no dm_control)."""

from acorn.sim.aloha import AlohaSim, Observation, StepResult
from acorn.sim.commands import command_limits, validate_command
from acorn.sim.config import SimConfig
from acorn.sim.constants import DT, JOINT_NAMES, START_ARM_POSE, sample_cube_pose, sample_insertion_pose
from acorn.sim.reward import MAX_REWARD, contact_stage, insertion_stage
from acorn.sim.tasks import TASKS, TaskSpec, sample_object_pose, task_spec

__all__ = [
    "TASKS",
    "AlohaSim",
    "DT",
    "JOINT_NAMES",
    "MAX_REWARD",
    "START_ARM_POSE",
    "Observation",
    "SimConfig",
    "StepResult",
    "TaskSpec",
    "command_limits",
    "contact_stage",
    "insertion_stage",
    "sample_cube_pose",
    "sample_insertion_pose",
    "sample_object_pose",
    "task_spec",
    "validate_command",
]
