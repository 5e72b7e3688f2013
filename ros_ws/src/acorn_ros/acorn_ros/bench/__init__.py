"""Benchmarks and profiling that need the ROS stack (``acorn bench stack|realtime``)."""
