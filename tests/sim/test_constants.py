import gym_aloha.constants as aloha
import mujoco
import numpy as np
import pytest
from gym_aloha.utils import sample_box_pose

from acorn.errors import ConfigError
from acorn.sim import DT, JOINT_NAMES, START_ARM_POSE, constants, sample_cube_pose


def test_joint_names_dt_and_start_pose_match_gym_aloha():
    assert list(JOINT_NAMES) == aloha.JOINTS
    assert DT == aloha.DT
    np.testing.assert_array_equal(START_ARM_POSE, aloha.START_ARM_POSE)


def test_gripper_normalisation_matches_gym_aloha():
    values = np.linspace(-0.2, 1.2, 15)
    np.testing.assert_array_equal(
        constants.unnormalize_gripper_position(values), aloha.unnormalize_puppet_gripper_position(values)
    )
    positions = np.linspace(0.01, 0.06, 11)
    np.testing.assert_array_equal(
        constants.normalize_gripper_position(positions), aloha.normalize_puppet_gripper_position(positions)
    )


def test_arm_joint_ranges_match_the_compiled_model():
    model = mujoco.MjModel.from_xml_path(str(constants.JOINT_MODEL_XML))
    for side in ("left", "right"):
        for row, joint in enumerate(("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")):
            joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"vx300s_{side}/{joint}")
            np.testing.assert_allclose(model.jnt_range[joint_id], constants.ARM_JOINT_RANGES[row])


def test_model_substeps_give_fifty_hertz_control():
    model = mujoco.MjModel.from_xml_path(str(constants.JOINT_MODEL_XML))
    assert round(DT / model.opt.timestep) == 10


@pytest.mark.parametrize("seed", [0, 1, 7, 12345, 2**32 - 1])
def test_cube_pose_equals_gym_aloha_sampling(seed):
    np.testing.assert_array_equal(sample_cube_pose(seed), sample_box_pose(seed))


def test_cube_poses_lie_in_the_sampling_box():
    poses = np.stack([sample_cube_pose(seed) for seed in range(200)])  # (200, 7)
    assert poses[:, 0].min() >= 0.0 and poses[:, 0].max() <= 0.2
    assert poses[:, 1].min() >= 0.4 and poses[:, 1].max() <= 0.6
    np.testing.assert_array_equal(poses[:, 2], 0.05)
    np.testing.assert_array_equal(poses[:, 3:], np.tile([1.0, 0.0, 0.0, 0.0], (200, 1)))


@pytest.mark.parametrize("seed", [-1, 2**32, 1.5, "3", None, True])
def test_bad_seed_raises_config_error(seed):
    with pytest.raises(ConfigError, match="seed"):
        sample_cube_pose(seed)
