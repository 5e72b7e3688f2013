"""Checking 14-D joint commands and turning them into actuator targets."""

from __future__ import annotations

import numpy as np

from acorn.sim.constants import (
    ACTION_DIM,
    ARM_JOINT_RANGES,
    GRIPPER_COMMAND_RANGE,
    GRIPPER_INDICES,
    JOINT_NAMES,
    unnormalize_gripper_position,
)

# (14, 2) accepted [low, high] per command entry: the model's joint range for arm joints,
# GRIPPER_COMMAND_RANGE for the normalised grippers.
_COMMAND_LIMITS = np.concatenate(
    [ARM_JOINT_RANGES, [GRIPPER_COMMAND_RANGE], ARM_JOINT_RANGES, [GRIPPER_COMMAND_RANGE]]
)


def command_limits() -> np.ndarray:
    """``(14, 2)`` accepted [low, high] of each command entry ([rad]; grippers normalised)."""
    return _COMMAND_LIMITS.copy()


def validate_command(action: object) -> str | None:
    """Why a 14-D joint command would be refused, or None if it is acceptable.

    Refused: anything that is not a flat numeric vector of 14 entries, any NaN or Inf, an arm
    joint outside the model's joint range (inclusive), a gripper outside
    ``GRIPPER_COMMAND_RANGE``. The reason names the entry and its limits.
    """
    try:
        vector = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as error:
        return f"command is not numeric ({error})"
    if vector.ndim != 1 or vector.shape[0] != ACTION_DIM:
        return f"command must have shape ({ACTION_DIM},), got {vector.shape}"
    bad = ~np.isfinite(vector)
    if bad.any():
        names = ", ".join(JOINT_NAMES[i] for i in np.flatnonzero(bad))
        return f"command has NaN/Inf in {names}"
    low, high = _COMMAND_LIMITS[:, 0], _COMMAND_LIMITS[:, 1]
    outside = (vector < low) | (vector > high)
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        unit = "(normalised)" if i in GRIPPER_INDICES else "rad"
        return (
            f"command {JOINT_NAMES[i]}={vector[i]:.6g} is outside [{low[i]:.6g}, {high[i]:.6g}] {unit}"
            + (f" ({int(outside.sum())} entries out of range)" if outside.sum() > 1 else "")
        )
    return None


def command_to_ctrl(action: np.ndarray, ctrl: np.ndarray) -> None:
    """Write the 16 actuator targets for a 14-D command into ``ctrl`` (as gym-aloha does).

    Arm entries are copied; each normalised gripper value g becomes the finger targets
    (+p, -p) with p = unnormalize(g) [m]. MuJoCo clamps every target to its ctrlrange.
    """
    left_finger = unnormalize_gripper_position(action[6])
    right_finger = unnormalize_gripper_position(action[13])
    ctrl[0:6] = action[0:6]
    ctrl[6] = left_finger
    ctrl[7] = -left_finger
    ctrl[8:14] = action[7:13]
    ctrl[14] = right_finger
    ctrl[15] = -right_finger
