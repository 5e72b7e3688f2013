"""MuJoCo ALOHA transfer-cube on the plain mujoco API (gym-aloha's assets, no dm_control)."""

from acorn.sim.commands import command_limits, validate_command
from acorn.sim.config import SimConfig
from acorn.sim.constants import DT, JOINT_NAMES, START_ARM_POSE, sample_cube_pose
from acorn.sim.reward import MAX_REWARD, contact_stage
from acorn.sim.transfer_cube import Observation, StepResult, TransferCubeSim

__all__ = [
    "DT",
    "JOINT_NAMES",
    "MAX_REWARD",
    "START_ARM_POSE",
    "Observation",
    "SimConfig",
    "StepResult",
    "TransferCubeSim",
    "command_limits",
    "contact_stage",
    "sample_cube_pose",
    "validate_command",
]
