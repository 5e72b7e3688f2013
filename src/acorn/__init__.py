"""ACT-ACORN: ACT trained with the ACORN objective, deployed and scored as a ROS 2 stack.

The package is ROS-free: simulation, policy, objective, noise, safety metrics and bag I/O live
here and are driven by tests without DDS. The ROS 2 nodes in the ROS package under ``ros_ws/src/`` are thin
adapters over it.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
