# An Interbotix ALOHA naming: the two follower arms' joints under per-arm prefixes in one merged
# /joint_states, each gripper as the Interbotix gripper joint [rad]. Closed and open are ALOHA's
# PUPPET_GRIPPER_JOINT_CLOSE / _OPEN (-0.6213 / 1.4910 rad, as in ACT's and gym-aloha's
# constants.py). Copy and edit this file if your robot names its joints otherwise.
name: interbotix_aloha
joints:
  left_arm_waist: follower_left/waist
  left_arm_shoulder: follower_left/shoulder
  left_arm_elbow: follower_left/elbow
  left_arm_forearm_roll: follower_left/forearm_roll
  left_arm_wrist_angle: follower_left/wrist_angle
  left_arm_wrist_rotate: follower_left/wrist_rotate
  left_arm_gripper: follower_left/gripper
  right_arm_waist: follower_right/waist
  right_arm_shoulder: follower_right/shoulder
  right_arm_elbow: follower_right/elbow
  right_arm_forearm_roll: follower_right/forearm_roll
  right_arm_wrist_angle: follower_right/wrist_angle
  right_arm_wrist_rotate: follower_right/wrist_rotate
  right_arm_gripper: follower_right/gripper
grippers:
  left_arm_gripper: {closed: -0.6213, open: 1.4910}
  right_arm_gripper: {closed: -0.6213, open: 1.4910}
