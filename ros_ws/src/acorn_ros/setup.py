from glob import glob

from setuptools import find_packages, setup

package_name = "acorn_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ACT-ACORN developers",
    maintainer_email="acorn@example.org",
    description="ROS 2 nodes of the ACT-ACORN stack (thin adapters over the acorn library)",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_bridge_node = acorn_ros.entry:sim_bridge_node",
            "acorn_policy_node = acorn_ros.entry:acorn_policy_node",
            "noise_injector_node = acorn_ros.entry:noise_injector_node",
            "safety_monitor_node = acorn_ros.entry:safety_monitor_node",
        ],
        # the `acorn` CLI's commands and bench targets that run on ROS 2 (acorn.commands finds them)
        "acorn.commands": [
            "run = acorn_ros.commands.run",
            "eval = acorn_ros.commands.evaluate",
            "replay = acorn_ros.commands.replay",
            "watch = acorn_ros.commands.watch",
            "foxglove = acorn_ros.commands.foxglove",
            "robot = acorn_ros.commands.robot",
        ],
        "acorn.bench": [
            "stack = acorn_ros.bench.stack",
            "realtime = acorn_ros.bench.realtime",
            "latency = acorn_ros.bench.latency",
        ],
    },
)
