"""Toward real robots (issue 29): what a robot's standard interfaces need from the stack, ROS-free.

:mod:`acorn.robot.joint_map` maps a robot's joint names and gripper units to the policy's 14-D
order and back; the shipped maps are in ``acorn/robot/joint_maps/`` (:func:`shipped_joint_maps`).
:mod:`acorn.robot.follower` follows JointTrajectory messages as ros2_control's
joint_trajectory_controller does; :mod:`acorn.robot.sim_robot` is the sim as such a robot
(free-running ticks, joint states and camera out, trajectories in, a reset).
"""

from acorn.robot.follower import TrajectoryFollower, TrajectoryRefused
from acorn.robot.joint_map import GripperMap, JointMap, JointMapError, load_joint_map, shipped_joint_maps

__all__ = [
    "GripperMap",
    "JointMap",
    "JointMapError",
    "TrajectoryFollower",
    "TrajectoryRefused",
    "load_joint_map",
    "shipped_joint_maps",
]
