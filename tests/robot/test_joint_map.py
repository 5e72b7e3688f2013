"""Joint maps: a robot's JointState names and gripper units <-> the policy's 14-D vector."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from acorn.robot import JointMapError, load_joint_map, shipped_joint_maps
from acorn.task import JOINT_NAMES

ARM_JOINTS = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate", "gripper")


def test_the_sim_and_an_interbotix_aloha_naming_are_shipped() -> None:
    assert shipped_joint_maps() == ("interbotix_aloha", "sim")


def test_the_sim_map_is_the_identity_both_ways() -> None:
    joint_map = load_joint_map("sim")
    vector = np.linspace(-1.0, 1.0, 14)
    np.testing.assert_array_equal(joint_map.to_policy(JOINT_NAMES, vector), vector)
    names, positions = joint_map.to_robot(vector)
    assert names == JOINT_NAMES
    np.testing.assert_array_equal(positions, vector)


def test_interbotix_joint_states_in_any_order_with_extra_joints_give_the_policys_vector() -> None:
    from gym_aloha.constants import normalize_puppet_gripper_joint, unnormalize_puppet_gripper_joint

    joint_map = load_joint_map("interbotix_aloha")
    rng = np.random.default_rng(0)
    robot = {f"follower_{side}/{joint}": float(rng.normal()) for side in ("left", "right") for joint in ARM_JOINTS}
    robot |= {"follower_left/left_finger": 0.03, "follower_right/right_finger": -0.03}  # not used by the policy
    names = list(robot)[::-1]
    vector = joint_map.to_policy(names, [robot[name] for name in names])
    for index, policy_joint in enumerate(JOINT_NAMES):
        side, joint = policy_joint.split("_arm_")
        raw = robot[f"follower_{side}/{joint}"]
        expected = normalize_puppet_gripper_joint(raw) if joint == "gripper" else raw
        assert vector[index] == pytest.approx(expected, abs=1e-12), policy_joint
    names_out, positions = joint_map.to_robot(np.stack([vector, vector]))  # a chunk of two points
    assert names_out[6] == "follower_left/gripper" and positions.shape == (2, 14)
    np.testing.assert_allclose(positions[1, 6], unnormalize_puppet_gripper_joint(vector[6]), atol=1e-12)
    np.testing.assert_allclose(positions[0], [robot[name] for name in names_out], atol=1e-12)


def test_a_robot_lacking_joints_is_refused_naming_the_missing_ones() -> None:
    joint_map = load_joint_map("interbotix_aloha")
    names = [f"follower_left/{joint}" for joint in ARM_JOINTS]  # the right arm is not there
    with pytest.raises(JointMapError, match="lack 7 joint.*follower_right/waist, follower_right/shoulder"):
        joint_map.indices(names)
    with pytest.raises(JointMapError, match="lack 14 joint"):
        load_joint_map("interbotix_aloha").to_policy(list(JOINT_NAMES), np.zeros(14))  # the sim's names


def _write(tmp_path: Path, document: object) -> Path:
    path = tmp_path / "map.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["joints"].pop("right_arm_elbow"), "missing: right_arm_elbow"),
        (lambda d: d["joints"].update(base="x"), "not policy joints: base"),
        (lambda d: d["joints"].update(right_arm_elbow="left_arm_elbow"), "left_arm_elbow named for two"),
        (lambda d: d["joints"].update(right_arm_elbow=""), "right_arm_elbow must be a non-empty name"),
        (lambda d: d.update(grippers={"left_arm_gripper": {"closed": 1.0}}), "needs exactly 'closed' and 'open'"),
        (lambda d: d.update(grippers={"left_arm_gripper": {"closed": 1.0, "open": 1.0}}), "two different"),
        (lambda d: d.update(grippers={"left_arm_elbow": {"closed": 0.0, "open": 1.0}}), "not gripper joints"),
    ],
)
def test_a_bad_joint_map_file_is_refused_saying_what_is_wrong(tmp_path: Path, edit, message: str) -> None:  # type: ignore[no-untyped-def]
    document = {"name": "mine", "joints": {name: name for name in JOINT_NAMES}}
    edit(document)
    with pytest.raises(JointMapError, match=message):
        load_joint_map(_write(tmp_path, document))


def test_an_unknown_map_name_lists_the_shipped_ones() -> None:
    with pytest.raises(JointMapError, match="give a shipped one \\(interbotix_aloha, sim\\)"):
        load_joint_map("ur5")


def test_gripper_velocities_scale_without_the_offset() -> None:
    joint_map = load_joint_map("interbotix_aloha")
    names = list(joint_map.robot_names)
    velocity = joint_map.to_policy(names, np.ones(14), velocity=True)
    assert velocity[0] == 1.0 and velocity[6] == pytest.approx(1.0 / (1.4910 + 0.6213))
