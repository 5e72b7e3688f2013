"""Launching the stack over ROS 2: the node processes, the launcher node that drives them, ``acorn run``."""
