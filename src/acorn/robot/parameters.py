"""The robot-mode parameters the nodes share, defined once (each node takes the ones it uses).

``controller_topic``: the JointTrajectory topic of the robot's joint_trajectory_controller (what
the sim follows in its ros2_control face, where the policy's plans go, what the noise node
publishes and the monitor records as the executed commands). ``plan_topic``: the policy's own
plans before noise, when a noise node sits between it and the controller (the launcher then points
the policy's ``controller_topic`` there). ``robot_joint_state_topic`` / ``robot_image_topic``:
the robot's joint_state_broadcaster and camera topics. ``joint_map``: the robot's joint names and
gripper units (:mod:`acorn.robot.joint_map`).
"""

from __future__ import annotations

from typing import Final

from acorn.deploy.parameters import ParameterSpec
from acorn.errors import ConfigError

CONTROLLER_TOPIC: Final = "/arm_controller/joint_trajectory"
#: Where the policy sends its plans when a noise node perturbs them on the way to the controller.
PLAN_TOPIC: Final = "/acorn/policy/trajectory"

_SPECS: Final[dict[str, ParameterSpec]] = {spec.name: spec for spec in (
    ParameterSpec("controller_topic", CONTROLLER_TOPIC,
                  "robot: the JointTrajectory topic of the robot's joint trajectory controller"),
    ParameterSpec("plan_topic", PLAN_TOPIC, "robot: the policy's plans before noise (JointTrajectory)"),
    ParameterSpec("robot_joint_state_topic", "/joint_states", "robot: the robot's sensor_msgs/JointState topic"),
    ParameterSpec("robot_image_topic", "/camera/top/image_raw", "robot: the camera's sensor_msgs/Image topic (rgb8)"),
    ParameterSpec("joint_map", "sim", "robot: the robot's joint names and gripper units (a shipped map: sim, "
                                      "interbotix_aloha; or a YAML file, acorn.robot.joint_map)"),
)}


def robot_parameters(*names: str) -> tuple[ParameterSpec, ...]:
    """The shared robot-mode parameters ``names``, in that order."""
    unknown = [name for name in names if name not in _SPECS]
    if unknown:
        raise ConfigError(f"no shared robot parameter {', '.join(unknown)}; there are {', '.join(_SPECS)}")
    return tuple(_SPECS[name] for name in names)
