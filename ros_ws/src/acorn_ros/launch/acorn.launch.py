"""The ACT-ACORN graph for ROS users: ``ros2 launch acorn_ros acorn.launch.py policy:=expert``.

A thin mirror of the Python launcher (``acorn run``, src/acorn/launcher): the same four nodes,
each given the package's ``config/<node>.yaml`` and then the same overrides the launcher writes
(mode, seed, image size, policy, noise preset, bag folder and labels). What the launcher adds on
top (a free ROS domain, waiting for discovery, calling the reset service per episode, the
summary) is not here: call ``ros2 service call /acorn/sim/reset std_srvs/srv/Trigger`` to start
each episode. For the camera frames to arrive intact, export the launcher's Fast DDS profile
first: ``export FASTRTPS_DEFAULT_PROFILES_FILE=<repo>/src/acorn/launcher/fastdds_profile.xml``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = "acorn_ros"
# Same names and order as acorn.launcher.config.NODES.
NODES = ("sim_bridge_node", "acorn_policy_node", "noise_injector_node", "safety_monitor_node")

ARGUMENTS = {
    "policy": ("expert", "checkpoint folder (ours or LeRobot's) or 'expert'"),
    "noise": ("none", "noise preset: none, light, normal, heavy"),
    "mode": ("lockstep", "lockstep or realtime"),
    "seed": ("0", "seed of the first episode (each reset uses it and increments it)"),
    "image_height": ("480", "camera frame height [px]"),
    "image_width": ("640", "camera frame width [px]"),
    "max_steps": ("400", "control steps per episode"),
    "bag_dir": ("bags", "folder the safety monitor writes bags into"),
    "record": ("true", "start the safety monitor (records the bags)"),
}


def generate_launch_description() -> LaunchDescription:
    config_dir = os.path.join(get_package_share_directory(PACKAGE), "config")
    arg = LaunchConfiguration
    height = ParameterValue(arg("image_height"), value_type=int)
    width = ParameterValue(arg("image_width"), value_type=int)
    overrides = {
        "sim_bridge_node": {
            "mode": arg("mode"),
            "seed": ParameterValue(arg("seed"), value_type=int),
            "image_height": height,
            "image_width": width,
            "max_steps": ParameterValue(arg("max_steps"), value_type=int),
            "publish_images": True,
        },
        "acorn_policy_node": {"policy": arg("policy"), "mode": arg("mode"), "image_height": height, "image_width": width},
        "noise_injector_node": {"preset": arg("noise"), "mode": arg("mode")},
        "safety_monitor_node": {
            "bag_dir": arg("bag_dir"), "policy_name": arg("policy"), "noise_preset": arg("noise"), "mode": arg("mode"),
        },
    }
    actions = [DeclareLaunchArgument(name, default_value=default, description=text) for name, (default, text) in ARGUMENTS.items()]
    for node in NODES:
        actions.append(
            Node(
                package=PACKAGE,
                executable=node,
                name=node,
                output="screen",
                parameters=[os.path.join(config_dir, f"{node}.yaml"), overrides[node]],
                condition=IfCondition(arg("record")) if node == "safety_monitor_node" else None,
            )
        )
    return LaunchDescription(actions)
