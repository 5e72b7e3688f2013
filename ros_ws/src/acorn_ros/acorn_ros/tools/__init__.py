"""The ROS side of the CLI tools: bag replay, the live safety view, the Foxglove bridge."""
