"""ROS 2 adapters of the ACT-ACORN stack; the work is done by the ``acorn`` library."""
