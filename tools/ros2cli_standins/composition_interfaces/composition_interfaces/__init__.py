"""TEST-ONLY STAND-IN for ROS 2's ``composition_interfaces`` (installed by ``make ros2-cli``).

``launch_ros.actions`` imports ``composition_interfaces.srv`` at import time, for composable
node containers; the real package is an ament_cmake interface package with generated C type
support and is not on PyPI. The ACT-ACORN launch file starts plain nodes only, so this module
exists to be imported: using any of its services raises, naming why.
"""
