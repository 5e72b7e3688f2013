import numpy as np
import pytest

from acorn.sim import START_ARM_POSE, validate_command
from acorn.sim.commands import command_limits, command_to_ctrl
from acorn.sim.constants import unnormalize_gripper_position


def start_command() -> np.ndarray:
    """The start pose as a 14-D command (grippers closed-ish at normalised 0.1)."""
    return np.concatenate([START_ARM_POSE[:6], [0.1], START_ARM_POSE[8:14], [0.1]])


def test_start_pose_command_is_accepted():
    assert validate_command(start_command()) is None


def test_command_at_the_exact_limits_is_accepted():
    limits = command_limits()
    assert validate_command(limits[:, 0]) is None
    assert validate_command(limits[:, 1]) is None


@pytest.mark.parametrize("length", [0, 13, 15, 16])
def test_command_with_wrong_length_is_refused(length):
    reason = validate_command(np.zeros(length))
    assert reason is not None and "shape (14,)" in reason


def test_two_dimensional_command_is_refused():
    assert "shape (14,)" in validate_command(np.zeros((1, 14)))


def test_non_numeric_command_is_refused():
    assert "not numeric" in validate_command(["a"] * 14)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_command_with_nan_or_inf_is_refused_naming_the_joint(bad):
    command = start_command()
    command[9] = bad
    assert validate_command(command) == "command has NaN/Inf in right_arm_elbow"


def test_arm_joint_beyond_its_range_is_refused():
    command = start_command()
    command[1] = -1.9  # shoulder range is [-1.85005, 1.25664]
    reason = validate_command(command)
    assert reason is not None and "left_arm_shoulder=-1.9" in reason and "rad" in reason


@pytest.mark.parametrize("value", [-0.51, 1.51, 30.0])
def test_gripper_beyond_its_normalised_range_is_refused(value):
    command = start_command()
    command[13] = value
    reason = validate_command(command)
    assert reason is not None and "right_arm_gripper" in reason and "normalised" in reason


def test_gripper_slightly_beyond_unit_range_is_accepted_for_noise_headroom():
    command = start_command()
    command[6], command[13] = -0.3, 1.32
    assert validate_command(command) is None


def test_command_to_ctrl_maps_grippers_to_opposite_finger_targets():
    command = start_command()
    command[6], command[13] = 1.0, 0.0
    ctrl = np.zeros(16)
    command_to_ctrl(command, ctrl)
    np.testing.assert_array_equal(ctrl[0:6], command[0:6])
    np.testing.assert_array_equal(ctrl[8:14], command[7:13])
    assert ctrl[6] == -ctrl[7] == unnormalize_gripper_position(1.0)
    assert ctrl[14] == -ctrl[15] == unnormalize_gripper_position(0.0)
