"""The launcher behind ``acorn run``: the four nodes as processes in an isolated ROS domain."""
