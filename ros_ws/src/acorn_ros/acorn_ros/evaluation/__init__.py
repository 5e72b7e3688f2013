"""The ROS side of a sweep: one task of seeds through the full stack."""
