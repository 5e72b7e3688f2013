"""The ACT-ACORN graph for ROS users: ``ros2 launch acorn_ros acorn.launch.py policy:=expert``.

The launch file is ``acorn run``'s configuration: its arguments are
``acorn.launcher.launch_arguments.LAUNCH_ARGUMENTS`` with RunConfig's defaults, they are checked by
RunConfig (an unknown noise preset, a missing checkpoint or references file stops the launch
with the reason), and each node gets the package's ``config/<node>.yaml`` and then exactly the
parameters the launcher gives it (``node_parameters``: the automatic image_period of a
checkpoint, the references, the bag's expected size...). What the launcher adds on top (a free
ROS domain, waiting for discovery, calling the reset service per episode, the summary) is not
here: start each episode with ``ros2 service call /acorn/sim/reset acorn_interfaces/srv/Reset
"{seed: 42}"`` (``/<namespace>/sim/reset`` with ``namespace:=<namespace>``; ``{}`` takes the sim's
``seed`` parameter).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from acorn.launcher.config import check_policy, node_parameters
from acorn.launcher.launch_arguments import LAUNCH_ARGUMENTS, launch_defaults, run_config_from_launch
from launch import LaunchDescription

PACKAGE = "acorn_ros"


def _nodes(context, *args, **kwargs):
    config = run_config_from_launch({name: LaunchConfiguration(name).perform(context) for name in LAUNCH_ARGUMENTS})
    check_policy(config)
    parameters = node_parameters(config)
    config_dir = os.path.join(get_package_share_directory(PACKAGE), "config")
    return [
        Node(
            package=PACKAGE, executable=node, name=node, namespace=config.namespace, output="screen",
            parameters=[os.path.join(config_dir, f"{node}.yaml"), parameters[node]],
        )
        for node in config.nodes
    ]


def generate_launch_description() -> LaunchDescription:
    defaults = launch_defaults()
    arguments = [
        DeclareLaunchArgument(name, default_value=defaults[name], description=text)
        for name, text in LAUNCH_ARGUMENTS.items()
    ]
    return LaunchDescription([*arguments, OpaqueFunction(function=_nodes)])
