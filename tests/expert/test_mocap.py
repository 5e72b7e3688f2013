import numpy as np
import pytest

from acorn.expert import MocapAloha, plan_episode
from acorn.expert.mocap import GripperPose
from acorn.sim import sample_cube_pose


def test_weld_relative_pose_is_rewritten_to_a_tcp_ahead_of_each_gripper():
    mocap = MocapAloha()
    np.testing.assert_allclose(mocap.tcp_offsets, [[0.1347, 0.0, -0.002]] * 2, atol=1e-4)
    np.testing.assert_array_equal(mocap.model.eq_data[:, 6:10], [[1.0, 0.0, 0.0, 0.0]] * 2)


def test_mocap_starts_on_the_tcp_so_holding_still_does_not_move_the_arms():
    mocap = MocapAloha()
    start = mocap.reset(sample_cube_pose(0))
    joints = mocap.joint_positions()
    for _ in range(5):
        mocap.step(start, (0.0, 0.0))
    for reached, target in zip(mocap.tcp_poses(), start, strict=True):
        assert np.linalg.norm(reached.xyz - target.xyz) < 1e-3
    np.testing.assert_allclose(mocap.joint_positions()[:6], joints[:6], atol=5e-3)


def test_unhandled_weld_offsets_leave_the_gripper_13_cm_off_its_mocap():
    mocap = MocapAloha(rewrite_weld_relpose=False)
    start = mocap.reset(sample_cube_pose(0))  # gym-aloha's way: mocaps on the gripper frames
    for _ in range(25):
        mocap.step(start, (0.0, 0.0))
    errors = [np.linalg.norm(reached.xyz - target.xyz) for reached, target in zip(mocap.tcp_poses(), start, strict=True)]
    assert min(errors) > 0.10


@pytest.mark.parametrize("seed", [0, 3])
def test_tcp_tracks_the_scripted_waypoints_within_a_few_millimetres(seed):
    error = plan_episode(seed).tracking_error  # (T, 2) [m]
    assert error.mean() < 0.005
    assert error.max() < 0.03


def test_right_forearm_roll_stays_near_zero_instead_of_flipping():
    for seed in (2, 6):  # seeds whose right wrist flipped by pi without the posture spring
        joints = plan_episode(seed).mocap_joint_positions  # (T + 1, 14)
        assert np.abs(joints[:, 10]).max() < 1.0


def test_step_moves_the_tcp_towards_a_new_target():
    mocap = MocapAloha()
    left, right = mocap.reset(sample_cube_pose(0))
    target = GripperPose(right.xyz + [0.0, 0.0, -0.01], right.quat)
    for _ in range(10):
        mocap.step((left, target), (0.0, 0.0))
    assert np.linalg.norm(mocap.tcp_poses()[1].xyz - target.xyz) < 2e-3
