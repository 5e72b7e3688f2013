# The simulator's own naming (sim_bridge_node's /joint_states): the policy's joint names and
# gripper units (0 closed, 1 open), so the map is the identity.
name: sim
joints:
  left_arm_waist: left_arm_waist
  left_arm_shoulder: left_arm_shoulder
  left_arm_elbow: left_arm_elbow
  left_arm_forearm_roll: left_arm_forearm_roll
  left_arm_wrist_angle: left_arm_wrist_angle
  left_arm_wrist_rotate: left_arm_wrist_rotate
  left_arm_gripper: left_arm_gripper
  right_arm_waist: right_arm_waist
  right_arm_shoulder: right_arm_shoulder
  right_arm_elbow: right_arm_elbow
  right_arm_forearm_roll: right_arm_forearm_roll
  right_arm_wrist_angle: right_arm_wrist_angle
  right_arm_wrist_rotate: right_arm_wrist_rotate
  right_arm_gripper: right_arm_gripper
